//! Conversions between row-major RGB8 buffers and OpenCV `Mat`s, and the thesis's 320x240
//! working resolution (Appendix A resizes every frame to 320x240 before SIFT).

use opencv::core::{self, Mat, MatTraitConst, MatTraitConstManual, Size, Vec3b};
use opencv::imgproc;

use super::VisionError;
use crate::backend::CameraFrame;

/// Width of the working image (px): the thesis matched SIFT features at 320x240 (Appendix A).
pub const WORK_WIDTH_PX: u32 = 320;
/// Height of the working image (px), see [`WORK_WIDTH_PX`].
pub const WORK_HEIGHT_PX: u32 = 240;

/// An axis-aligned pixel rectangle: top-left corner `(u_px, v_px)` and size. It may reach
/// outside the image; users clip it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PixelRect {
    /// Left column (px).
    pub u_px: i32,
    /// Top row (px).
    pub v_px: i32,
    /// Width (px).
    pub width_px: i32,
    /// Height (px).
    pub height_px: i32,
}

impl PixelRect {
    /// The part of the rectangle inside a `width_px` x `height_px` image, or `None` when empty.
    pub fn clipped(&self, width_px: u32, height_px: u32) -> Option<PixelRect> {
        let w = i64::from(width_px);
        let h = i64::from(height_px);
        let u0 = i64::from(self.u_px).max(0);
        let v0 = i64::from(self.v_px).max(0);
        let u1 = (i64::from(self.u_px) + i64::from(self.width_px)).min(w);
        let v1 = (i64::from(self.v_px) + i64::from(self.height_px)).min(h);
        if u1 <= u0 || v1 <= v0 {
            return None;
        }
        Some(PixelRect {
            u_px: i32::try_from(u0).ok()?,
            v_px: i32::try_from(v0).ok()?,
            width_px: i32::try_from(u1 - u0).ok()?,
            height_px: i32::try_from(v1 - v0).ok()?,
        })
    }
}

/// Per-axis scale from a frame's pixels to working-image pixels (`<= 1`; 1 when the frame
/// already fits 320x240). Pixel centres map onto pixel centres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkScale {
    /// Working width over frame width.
    pub sx: f64,
    /// Working height over frame height.
    pub sy: f64,
}

impl WorkScale {
    /// The identity scale (frame already at working resolution).
    pub const IDENTITY: WorkScale = WorkScale { sx: 1.0, sy: 1.0 };

    /// Frame pixel -> working pixel.
    pub fn to_work(&self, p: [f64; 2]) -> [f64; 2] {
        [(p[0] + 0.5) * self.sx - 0.5, (p[1] + 0.5) * self.sy - 0.5]
    }

    /// Working pixel -> frame pixel.
    pub fn to_frame(&self, p: [f64; 2]) -> [f64; 2] {
        [(p[0] + 0.5) / self.sx - 0.5, (p[1] + 0.5) / self.sy - 0.5]
    }

    /// The 3x3 homogeneous matrix of [`WorkScale::to_work`].
    pub fn to_work_matrix(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::new(
            self.sx,
            0.0,
            0.5 * self.sx - 0.5,
            0.0,
            self.sy,
            0.5 * self.sy - 0.5,
            0.0,
            0.0,
            1.0,
        )
    }
}

/// Checks that `rgb` holds exactly `width_px * height_px * 3` bytes and that both sizes are
/// non-zero and fit OpenCV's `i32`; returns them as `i32`.
fn checked_dims(width_px: u32, height_px: u32, rgb: &[u8]) -> Result<(i32, i32), VisionError> {
    let bad = || VisionError::BadImage {
        width_px,
        height_px,
        len: rgb.len(),
    };
    let expected = (width_px as usize)
        .checked_mul(height_px as usize)
        .and_then(|n| n.checked_mul(3))
        .ok_or_else(bad)?;
    if width_px == 0 || height_px == 0 || expected != rgb.len() {
        return Err(bad());
    }
    let w = i32::try_from(width_px).map_err(|_| bad())?;
    let h = i32::try_from(height_px).map_err(|_| bad())?;
    Ok((w, h))
}

/// Copies a row-major RGB8 buffer into an owned `CV_8UC3` `Mat` (channels stay in RGB order).
pub fn rgb_to_mat(width_px: u32, height_px: u32, rgb: &[u8]) -> Result<Mat, VisionError> {
    let (w, h) = checked_dims(width_px, height_px, rgb)?;
    let borrowed = Mat::new_rows_cols_with_bytes::<Vec3b>(h, w, rgb)?;
    Ok(borrowed.try_clone()?)
}

/// Copies a [`CameraFrame`] into an owned `CV_8UC3` RGB `Mat`.
pub fn frame_to_mat(frame: &CameraFrame) -> Result<Mat, VisionError> {
    rgb_to_mat(frame.width_px, frame.height_px, &frame.rgb)
}

/// Copies a `CV_8UC3` RGB `Mat` into a [`CameraFrame`] stamped `t_s`.
pub fn mat_to_frame(mat: &Mat, t_s: f64) -> Result<CameraFrame, VisionError> {
    if mat.typ() != core::CV_8UC3 || mat.rows() <= 0 || mat.cols() <= 0 {
        return Err(VisionError::OpenCv {
            code: core::StsUnsupportedFormat,
            message: format!("expected a non-empty CV_8UC3 Mat, got type {}", mat.typ()),
        });
    }
    let owned;
    let continuous = if mat.is_continuous() {
        mat
    } else {
        owned = mat.try_clone()?;
        &owned
    };
    Ok(CameraFrame {
        t_s,
        width_px: u32::try_from(continuous.cols()).unwrap_or(0),
        height_px: u32::try_from(continuous.rows()).unwrap_or(0),
        rgb: continuous.data_bytes()?.to_vec(),
    })
}

/// The scale that fits a `width_px` x `height_px` frame inside 320x240 keeping its aspect
/// ratio (never enlarging), and the working size it gives.
pub fn work_scale(width_px: u32, height_px: u32) -> (WorkScale, Size) {
    let s = (f64::from(WORK_WIDTH_PX) / f64::from(width_px.max(1)))
        .min(f64::from(WORK_HEIGHT_PX) / f64::from(height_px.max(1)))
        .min(1.0);
    if s >= 1.0 {
        let size = Size::new(
            i32::try_from(width_px).unwrap_or(i32::MAX),
            i32::try_from(height_px).unwrap_or(i32::MAX),
        );
        return (WorkScale::IDENTITY, size);
    }
    let w = ((f64::from(width_px) * s).round() as i32).max(1);
    let h = ((f64::from(height_px) * s).round() as i32).max(1);
    let scale = WorkScale {
        sx: f64::from(w) / f64::from(width_px),
        sy: f64::from(h) / f64::from(height_px),
    };
    (scale, Size::new(w, h))
}

/// The frame as an 8-bit grey image at the working resolution, with the scale used.
pub fn work_gray(frame: &CameraFrame) -> Result<(Mat, WorkScale), VisionError> {
    let rgb = frame_to_mat(frame)?;
    let mut gray = Mat::default();
    imgproc::cvt_color(&rgb, &mut gray, imgproc::COLOR_RGB2GRAY, 0)?;
    let (scale, size) = work_scale(frame.width_px, frame.height_px);
    if scale == WorkScale::IDENTITY {
        return Ok((gray, scale));
    }
    let mut small = Mat::default();
    imgproc::resize(&gray, &mut small, size, 0.0, 0.0, imgproc::INTER_AREA)?;
    Ok((small, scale))
}
