//! `wmra hw check` and `wmra emulate`: the hardware path's devices and their emulators.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use super::CliError;
use crate::backend::hw::galil::Galil;
use crate::backend::hw::labjack::LabJack;
use crate::backend::hw::webcam::{Webcam, WebcamSettings};
use crate::backend::hw::HwConfig;
use crate::backend::sim::scene::Scenario;
use crate::emulate::rig::{Rig, RigAddrs};
use crate::model::RobotModel;

/// The bundled lab configuration.
pub const DEFAULT_HW_CONFIG: &str = "urdf/hw.toml";

/// `wmra hw ...`.
#[derive(Debug, clap::Subcommand)]
pub enum HwCommand {
    /// Connect to each device of the configuration and print what was found; exits non-zero
    /// naming anything missing.
    Check {
        /// Hardware configuration.
        #[arg(long, default_value = DEFAULT_HW_CONFIG)]
        config: PathBuf,
    },
}

/// Arguments of `wmra emulate`.
#[derive(Debug, clap::Args)]
pub struct EmulateArgs {
    /// Scenario the emulated robot lives in.
    #[arg(long, default_value = super::DEFAULT_SCENE)]
    pub scene: PathBuf,
    /// Wiring (channels, encoder scales, camera size) of the emulated devices.
    #[arg(long, default_value = DEFAULT_HW_CONFIG)]
    pub config: PathBuf,
    /// LabJack T7 Modbus TCP address.
    #[arg(long, default_value = "127.0.0.1:5020")]
    pub labjack: SocketAddr,
    /// Galil ASCII TCP address.
    #[arg(long, default_value = "127.0.0.1:2323")]
    pub galil: SocketAddr,
    /// MJPEG camera HTTP address.
    #[arg(long, default_value = "127.0.0.1:8081")]
    pub camera: SocketAddr,
    /// Stop after this many seconds (default: run until killed).
    #[arg(long)]
    pub duration_s: Option<f64>,
}

fn load_config(model: &RobotModel, path: &Path) -> Result<HwConfig, CliError> {
    HwConfig::load(path, model).map_err(|e| CliError::Usage {
        flag: "--config".into(),
        problem: e.to_string(),
    })
}

/// `wmra hw check`.
pub fn check(model: RobotModel, command: &HwCommand) -> Result<(), CliError> {
    let HwCommand::Check { config } = command;
    let hw = load_config(&model, config)?;
    let mut missing = Vec::new();
    match hw.labjack_addr() {
        Ok(addr) => match LabJack::connect(addr, Duration::from_secs_f64(hw.labjack.timeout_s)) {
            Ok(mut lj) => {
                let info = lj.info();
                println!(
                    "labjack {addr}: T{} serial {} firmware {:.4}",
                    info.product_id, info.serial, info.firmware
                );
                let lj_cfg = &hw.labjack;
                match lj.read_ain(&[lj_cfg.centre_tap_ain]) {
                    Ok(v) => println!(
                        "  centre tap AIN{}: {:.3} V (calibration {} V)",
                        lj_cfg.centre_tap_ain, v[0], hw.joystick.centre_v
                    ),
                    Err(e) => missing.push(format!("labjack AIN{}: {e}", lj_cfg.centre_tap_ain)),
                }
                let channels: Vec<u16> = lj_cfg.ir_ain.values().copied().collect();
                match lj.read_ain(&channels) {
                    Ok(volts) => {
                        for ((link, ch), v) in lj_cfg.ir_ain.iter().zip(volts) {
                            println!("  {link} AIN{ch}: {v:.3} V");
                        }
                    }
                    Err(e) => missing.push(format!("labjack IR channels {channels:?}: {e}")),
                }
            }
            Err(e) => missing.push(format!("labjack {addr}: {e}")),
        },
        Err(e) => missing.push(e.to_string()),
    }
    match hw.galil_addr() {
        Ok(addr) => match Galil::connect(addr, Duration::from_secs_f64(hw.galil.timeout_s)) {
            Ok(mut g) => {
                let info = g.info();
                println!("galil {addr}: {} serial {}", info.firmware, info.serial);
                match g.tell_position() {
                    Ok(tp) => println!("  axes A-H positions (counts): {tp:?}"),
                    Err(e) => missing.push(format!("galil {addr} TP: {e}")),
                }
            }
            Err(e) => missing.push(format!("galil {addr}: {e}")),
        },
        Err(e) => missing.push(e.to_string()),
    }
    let cam = &hw.camera;
    match Webcam::open(WebcamSettings {
        source: cam.source.clone(),
        width_px: cam.width_px,
        height_px: cam.height_px,
        stall_timeout_s: cam.stall_timeout_s,
        open_timeout_s: cam.open_timeout_s,
    }) {
        Ok(w) => match w.wait_first_frame(Duration::from_secs_f64(cam.open_timeout_s)) {
            Ok(()) => {
                let (width, height, fps, backend) = w.format();
                println!(
                    "camera {}: {width}x{height} at {fps:.1} Hz via {backend}, delivered at {}x{}",
                    cam.source, cam.width_px, cam.height_px
                );
            }
            Err(e) => missing.push(e.to_string()),
        },
        Err(e) => missing.push(e.to_string()),
    }
    if missing.is_empty() {
        println!("all devices present");
        Ok(())
    } else {
        Err(CliError::Usage {
            flag: "--config".into(),
            problem: format!("missing or failing: {}", missing.join("; ")),
        })
    }
}

/// `wmra emulate`: runs the rig until killed (or for `--duration-s`).
pub fn emulate(model: RobotModel, args: &EmulateArgs) -> Result<(), CliError> {
    let hw = load_config(&model, &args.config)?;
    let scenario = Scenario::load(&args.scene)?;
    let base_dir = args.scene.parent().map(PathBuf::from).unwrap_or_default();
    let addrs = RigAddrs {
        labjack: args.labjack,
        galil: args.galil,
        camera: args.camera,
    };
    let rig = Rig::start(model, &scenario, &base_dir, &hw, addrs).map_err(|e| CliError::Usage {
        flag: "--scene".into(),
        problem: e.to_string(),
    })?;
    let a = rig.addrs();
    println!(
        "emulating {} in real time: labjack {} galil {} camera http://{}/stream.mjpg",
        scenario.name, a.labjack, a.galil, a.camera
    );
    let start = std::time::Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(200));
        let (slips, error) = rig.health();
        if let Some(e) = error {
            return Err(CliError::Backend(crate::backend::BackendError::Device {
                device: "emulator".into(),
                message: e,
            }));
        }
        if slips > 0 && start.elapsed().as_secs() % 10 == 0 {
            tracing::warn!("the emulator fell behind real time {slips} times");
        }
        if args
            .duration_s
            .is_some_and(|d| start.elapsed().as_secs_f64() >= d)
        {
            return Ok(());
        }
    }
}
