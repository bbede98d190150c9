//! PNG plots of a trial's logs in the style of the thesis's chapter 5: the approach weights
//! against time (figure 5.3) and the commanded tool velocities (figures 5.4 and 5.5).
//!
//! Text needs a TrueType font, loaded at run time from [`FONT_PATH`] (Debian's
//! `fonts-dejavu-core`, installed by `scripts/setup.sh`).

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::control::log::{VelocityRow, WeightsRow};

/// A drawing error of the bitmap backend.
type DrawError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// The font the plots' text is drawn with.
pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
/// Width of both plots (px).
pub const PLOT_WIDTH_PX: u32 = 800;
/// Height of `weights.png` (px).
pub const WEIGHTS_HEIGHT_PX: u32 = 500;
/// Height of `velocities.png` (px): two panels, translational over rotational.
pub const VELOCITIES_HEIGHT_PX: u32 = 800;
/// The font family name the plots ask plotters for.
const FAMILY: &str = "sans-serif";
/// Series colours, in order (a colour-blind-safe palette).
const PALETTE: [RGBColor; 3] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
];

/// Why a plot was not written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The font file could not be read.
    #[error("font {path}: {source} (install fonts-dejavu-core, scripts/setup.sh)")]
    FontMissing {
        /// The font's path.
        path: PathBuf,
        /// The read error.
        source: std::io::Error,
    },
    /// The font file is not a usable TrueType/OpenType font.
    #[error("font {0}: not a TrueType/OpenType font")]
    InvalidFont(PathBuf),
    /// Drawing failed.
    #[error("drawing {file}: {message}")]
    Draw {
        /// The plot's file name.
        file: String,
        /// What plotters reported.
        message: String,
    },
    /// Saving the PNG failed.
    #[error("saving {path}: {source}")]
    Save {
        /// The PNG's path.
        path: PathBuf,
        /// What the encoder reported.
        source: image::ImageError,
    },
}

/// Reads the font at `path` and registers it as the plots' font family. The bytes stay loaded
/// for the rest of the process (plotters keeps a static reference to them).
pub fn register_font_file(path: &Path) -> Result<(), PlotError> {
    let bytes = std::fs::read(path).map_err(|source| PlotError::FontMissing {
        path: path.to_path_buf(),
        source,
    })?;
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font(FAMILY, FontStyle::Normal, bytes)
        .map_err(|_| PlotError::InvalidFont(path.to_path_buf()))
}

/// Registers [`FONT_PATH`] once per process; later calls return the first call's outcome.
fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| register_font_file(Path::new(FONT_PATH)).map_err(|e| e.to_string()))
        .clone()
        .map_err(|message| PlotError::Draw {
            file: "font".into(),
            message,
        })
}

/// One named time series.
struct Series<'a> {
    name: &'a str,
    points: Vec<(f64, f64)>,
}

/// How a panel's y axis is scaled.
#[derive(Clone, Copy, PartialEq)]
enum YScale {
    Linear,
    /// Log10; values at or below zero are left out.
    Log,
}

/// One panel: a title, axis labels and its series.
struct Panel<'a> {
    title: &'a str,
    y_label: &'a str,
    scale: YScale,
    series: Vec<Series<'a>>,
}

/// The time span of the points, widened to at least 1 s (s).
fn time_range(series: &[Series]) -> Range<f64> {
    let ts = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let lo = ts.clone().fold(f64::INFINITY, f64::min);
    let hi = ts.fold(f64::NEG_INFINITY, f64::max);
    if lo.is_finite() && hi.is_finite() && hi - lo >= 1.0 {
        lo..hi
    } else if lo.is_finite() {
        lo..lo + 1.0
    } else {
        0.0..1.0
    }
}

/// The value span of the points with a 5 % margin; a flat or empty series gets a unit span.
fn value_range(series: &[Series], scale: YScale) -> Range<f64> {
    let vs = series.iter().flat_map(|s| s.points.iter().map(|p| p.1));
    let lo = vs.clone().fold(f64::INFINITY, f64::min);
    let hi = vs.fold(f64::NEG_INFINITY, f64::max);
    match scale {
        YScale::Log if lo.is_finite() && hi > lo => lo / 1.5..hi * 1.5,
        YScale::Log if lo.is_finite() => lo / 10.0..lo * 10.0,
        YScale::Log => 0.1..10.0,
        YScale::Linear if lo.is_finite() && hi - lo > 1e-9 => {
            let m = 0.05 * (hi - lo);
            lo - m..hi + m
        }
        YScale::Linear if lo.is_finite() => lo - 1.0..lo + 1.0,
        YScale::Linear => -1.0..1.0,
    }
}

/// Draws one panel into `area`.
fn draw_panel(area: &DrawingArea<BitMapBackend, Shift>, panel: &Panel) -> Result<(), DrawError> {
    let x = time_range(&panel.series);
    let y = value_range(&panel.series, panel.scale);
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(panel.title, (FAMILY, 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70);
    match panel.scale {
        YScale::Linear => draw_series(&mut builder.build_cartesian_2d(x, y)?, panel),
        YScale::Log => draw_series(&mut builder.build_cartesian_2d(x, y.log_scale())?, panel),
    }
}

/// Draws the mesh, the panel's series and their legend on a chart whose y axis is `Y`.
fn draw_series<'a, Y>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<RangedCoordf64, Y>>,
    panel: &Panel,
) -> Result<(), DrawError>
where
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(panel.y_label)
        .label_style((FAMILY, 14))
        .draw()?;
    for (s, color) in panel.series.iter().zip(PALETTE.iter().cycle()) {
        let points = s.points.iter().copied().filter(|p| {
            p.0.is_finite() && p.1.is_finite() && (panel.scale == YScale::Linear || p.1 > 0.0)
        });
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))?
            .label(s.name)
            .legend(move |(lx, ly)| {
                PathElement::new(vec![(lx, ly), (lx + 20, ly)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font((FAMILY, 14))
        .draw()
}

/// Draws `panels` stacked vertically into a white `width x height` RGB image and saves it as a
/// PNG at `path`.
fn save_panels(path: &Path, width: u32, height: u32, panels: &[Panel]) -> Result<(), PlotError> {
    ensure_font()?;
    let file = path
        .file_name()
        .map_or_else(String::new, |f| f.to_string_lossy().into_owned());
    let draw_error = |e: DrawError| PlotError::Draw {
        file: file.clone(),
        message: e.to_string(),
    };
    let mut rgb = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (area, panel) in areas.iter().zip(panels) {
            draw_panel(area, panel).map_err(draw_error)?;
        }
        root.present().map_err(draw_error)?;
    }
    image::save_buffer(path, &rgb, width, height, image::ExtendedColorType::Rgb8).map_err(
        |source| PlotError::Save {
            path: path.to_path_buf(),
            source,
        },
    )
}

/// Writes `weights.png`: w_x (eq. 3.1), w_phi (eq. 3.3 / 3.5) and the arm weight (eq. 3.4)
/// against time (s) during the approach, on a log scale (they span several decades), as in
/// the thesis's figure 5.3.
pub fn plot_weights(path: &Path, rows: &[WeightsRow]) -> Result<(), PlotError> {
    let series = |name, f: fn(&WeightsRow) -> f64| Series {
        name,
        points: rows.iter().map(|r| (r.t_s, f(r))).collect(),
    };
    let panel = Panel {
        title: "Weights during the approach phase",
        y_label: "weight (log scale)",
        scale: YScale::Log,
        series: vec![
            series("w_x", |r| r.wx),
            series("w_phi", |r| r.wphi),
            series("w_arm", |r| r.warm),
        ],
    };
    save_panels(path, PLOT_WIDTH_PX, WEIGHTS_HEIGHT_PX, &[panel])
}

/// Writes `velocities.png`: the commanded tool twist in the arm-base frame against time (s):
/// Tx, Ty, Tz (m/s) above, wx, wy, wz (rad/s) below, as in the thesis's figures 5.4 and 5.5.
pub fn plot_velocities(path: &Path, rows: &[VelocityRow]) -> Result<(), PlotError> {
    let component = |name, i: usize| Series {
        name,
        points: rows.iter().map(|r| (r.t_s, r.twist[i])).collect(),
    };
    let panels = [
        Panel {
            title: "Translational velocities of the tool",
            y_label: "m/s",
            scale: YScale::Linear,
            series: vec![component("Tx", 0), component("Ty", 1), component("Tz", 2)],
        },
        Panel {
            title: "Rotational velocities of the tool",
            y_label: "rad/s",
            scale: YScale::Linear,
            series: vec![component("wx", 3), component("wy", 4), component("wz", 5)],
        },
    ];
    save_panels(path, PLOT_WIDTH_PX, VELOCITIES_HEIGHT_PX, &panels)
}
