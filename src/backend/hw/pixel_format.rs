//! Camera pixel formats to RGB: JPEG (MJPEG streams and V4L2's MJPG mode) through the `image`
//! crate, and V4L2's packed YUYV 4:2:2 through OpenCV; and the resize of a camera's native
//! frames to the configured size.

use opencv::core::{Mat, Size, Vec2b, Vec3b};
use opencv::imgproc;
use opencv::prelude::*;

/// Decodes a JPEG to (width px, height px, RGB bytes row-major from the top-left).
pub fn decode_jpeg(jpeg: &[u8]) -> Result<(u32, u32, Vec<u8>), String> {
    let img = image::load_from_memory_with_format(jpeg, image::ImageFormat::Jpeg)
        .map_err(|e| format!("JPEG frame of {} bytes: {e}", jpeg.len()))?
        .into_rgb8();
    Ok((img.width(), img.height(), img.into_raw()))
}

/// Converts a packed YUYV 4:2:2 image (2 bytes a pixel) to RGB bytes.
pub fn yuyv_to_rgb(width_px: u32, height_px: u32, yuyv: &[u8]) -> Result<Vec<u8>, String> {
    let need = width_px as usize * height_px as usize * 2;
    if yuyv.len() < need || width_px % 2 != 0 {
        return Err(format!(
            "YUYV frame of {} bytes for {width_px}x{height_px} (needs {need} bytes, even width)",
            yuyv.len()
        ));
    }
    let packed =
        Mat::new_rows_cols_with_bytes::<Vec2b>(height_px as i32, width_px as i32, &yuyv[..need])
            .map_err(|e| e.message)?;
    let mut rgb = Mat::default();
    imgproc::cvt_color_def(&packed, &mut rgb, imgproc::COLOR_YUV2RGB_YUYV)
        .map_err(|e| e.message)?;
    rgb.data_bytes().map(<[u8]>::to_vec).map_err(|e| e.message)
}

/// Resizes a row-major RGB8 image of `width_px` x `height_px` to `to` (width, height) px by
/// area averaging (OpenCV's `INTER_AREA`).
pub fn resize_rgb(
    width_px: u32,
    height_px: u32,
    rgb: &[u8],
    to: (u32, u32),
) -> Result<Vec<u8>, String> {
    let need = width_px as usize * height_px as usize * 3;
    let dims = [width_px, height_px, to.0, to.1].map(|d| i32::try_from(d).unwrap_or(0));
    if rgb.len() != need || dims.contains(&0) {
        return Err(format!(
            "RGB frame of {} bytes for {width_px}x{height_px} (needs {need} bytes) resized to {}x{}",
            rgb.len(),
            to.0,
            to.1
        ));
    }
    let [w, h, to_w, to_h] = dims;
    let src = Mat::new_rows_cols_with_bytes::<Vec3b>(h, w, rgb).map_err(|e| e.message)?;
    let mut resized = Mat::default();
    imgproc::resize(
        &src,
        &mut resized,
        Size::new(to_w, to_h),
        0.0,
        0.0,
        imgproc::INTER_AREA,
    )
    .map_err(|e| e.message)?;
    resized
        .data_bytes()
        .map(<[u8]>::to_vec)
        .map_err(|e| e.message)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_jpeg_decodes_to_its_size_and_colour() {
        let img = image::RgbImage::from_pixel(16, 8, image::Rgb([200, 40, 30]));
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
            .encode_image(&img)
            .unwrap();
        let (w, h, rgb) = decode_jpeg(&jpeg).unwrap();
        assert_eq!((w, h, rgb.len()), (16, 8, 16 * 8 * 3));
        for (got, want) in rgb[..3].iter().zip([200, 40, 30]) {
            assert!((i32::from(*got) - want).abs() < 6, "{:?}", &rgb[..3]);
        }
        let err = decode_jpeg(&jpeg[..20]).unwrap_err();
        assert!(err.contains("20 bytes"), "{err}");
    }

    #[test]
    fn yuyv_grey_and_red_convert_to_rgb() {
        // Y = 128 with neutral chroma is mid grey; BT.601 red (255, 0, 0) is Y 76, U 84, V 255.
        let grey = [128u8, 128, 128, 128];
        let rgb = yuyv_to_rgb(2, 1, &grey).unwrap();
        assert!(
            rgb.iter().all(|&c| (i32::from(c) - 128).abs() <= 2),
            "{rgb:?}"
        );
        let red = [76u8, 84, 76, 255];
        let rgb = yuyv_to_rgb(2, 1, &red).unwrap();
        assert!(rgb[0] > 240 && rgb[1] < 15 && rgb[2] < 15, "{rgb:?}");
        assert!(yuyv_to_rgb(4, 2, &grey).unwrap_err().contains("4x2"));
    }

    #[test]
    fn a_resize_averages_areas_and_refuses_a_short_buffer() {
        // 4x2: the left half black, the right half white -> 2x1: black, white.
        let mut rgb = Vec::new();
        for _row in 0..2 {
            for x in 0..4 {
                rgb.extend([if x < 2 { 0u8 } else { 255 }; 3]);
            }
        }
        assert_eq!(
            resize_rgb(4, 2, &rgb, (2, 1)).unwrap(),
            [0, 0, 0, 255, 255, 255]
        );
        let err = resize_rgb(4, 2, &rgb[..3], (2, 1)).unwrap_err();
        assert!(err.contains("4x2"), "{err}");
    }
}
