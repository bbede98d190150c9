//! Render targets, their copy to mappable buffers (rows padded to 256 bytes) and PNG output.

use std::path::Path;
use std::sync::mpsc;

use image::{ImageBuffer, ImageFormat, Luma, RgbImage};

use super::wgpu_util::{check, COLOR_FORMAT, DEPTH_OUT_FORMAT, ZBUF_FORMAT};
use super::{RenderError, RenderedFrame};

/// Both read-back targets have 4 bytes a pixel (RGBA8 and R32Float).
const BYTES_PER_PIXEL: u32 = 4;

/// The offscreen targets of one image size and the buffers they are copied into.
pub(super) struct Targets {
    width: u32,
    height: u32,
    /// Bytes of one row in the read-back buffers: `4 * width` rounded up to 256.
    padded_row: u32,
    color: wgpu::Texture,
    depth_out: wgpu::Texture,
    pub color_view: wgpu::TextureView,
    pub depth_out_view: wgpu::TextureView,
    pub zbuf_view: wgpu::TextureView,
    color_buf: wgpu::Buffer,
    depth_buf: wgpu::Buffer,
}

impl Targets {
    /// Targets for a `width` x `height` px image (both > 0, within the device's limits).
    pub fn new(device: &wgpu::Device, width: u32, height: u32) -> Targets {
        let texture = |label, format, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let out = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        let color = texture("colour", COLOR_FORMAT, out);
        let depth_out = texture("optical depth", DEPTH_OUT_FORMAT, out);
        let zbuf = texture(
            "depth buffer",
            ZBUF_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let padded_row = (BYTES_PER_PIXEL * width).div_ceil(align) * align;
        let buffer = |label| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: u64::from(padded_row) * u64::from(height),
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            })
        };
        let view = |t: &wgpu::Texture| t.create_view(&wgpu::TextureViewDescriptor::default());
        Targets {
            width,
            height,
            padded_row,
            color_view: view(&color),
            depth_out_view: view(&depth_out),
            zbuf_view: view(&zbuf),
            color,
            depth_out,
            color_buf: buffer("colour read-back"),
            depth_buf: buffer("depth read-back"),
        }
    }

    /// The image size (px).
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Records the copies of the colour target, and of the depth target when `depth`, into the
    /// read-back buffers.
    pub fn copy_to_buffers(&self, encoder: &mut wgpu::CommandEncoder, depth: bool) {
        let both = [
            (&self.color, &self.color_buf),
            (&self.depth_out, &self.depth_buf),
        ];
        for (texture, buffer) in &both[..if depth { 2 } else { 1 }] {
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(self.padded_row),
                        rows_per_image: Some(self.height),
                    },
                },
                wgpu::Extent3d {
                    width: self.width,
                    height: self.height,
                    depth_or_array_layers: 1,
                },
            );
        }
    }

    /// Waits for the copies, maps the colour buffer (and the depth buffer when `depth`) and
    /// unpads them into a frame (`depth_m` empty without `depth`). A stored depth of 0 (the
    /// clear value; drawn surfaces are at least the near plane away) becomes infinity.
    pub fn read(&self, device: &wgpu::Device, depth: bool) -> Result<RenderedFrame, RenderError> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let (tx, rx) = mpsc::channel();
        let buffers = [&self.color_buf, &self.depth_buf];
        let buffers = &buffers[..if depth { 2 } else { 1 }];
        for (i, buffer) in buffers.iter().enumerate() {
            let tx = tx.clone();
            buffer.map_async(wgpu::MapMode::Read, .., move |r| {
                // The receiver lives until both callbacks ran; a send cannot fail before.
                let _ = tx.send((i, r));
            });
        }
        drop(tx);
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Gpu {
                stage: "waiting for the read-back",
                message: e.to_string(),
            })?;
        for (_, result) in rx.iter() {
            result.map_err(|e| RenderError::Gpu {
                stage: "mapping the read-back buffers",
                message: e.to_string(),
            })?;
        }
        let row = (BYTES_PER_PIXEL * self.width) as usize;
        let (w, h) = (self.width as usize, self.height as usize);
        let mut rgb = Vec::with_capacity(w * h * 3);
        let mut depth_m = Vec::with_capacity(if depth { w * h } else { 0 });
        {
            let mapped = |b: &wgpu::Buffer| {
                b.get_mapped_range(..).map_err(|e| RenderError::Gpu {
                    stage: "reading the mapped buffers",
                    message: e.to_string(),
                })
            };
            let colour = mapped(&self.color_buf)?;
            for y in 0..h {
                let start = y * self.padded_row as usize;
                for px in colour[start..start + row].chunks_exact(4) {
                    rgb.extend_from_slice(&px[..3]);
                }
            }
            if depth {
                let stored = mapped(&self.depth_buf)?;
                for y in 0..h {
                    let start = y * self.padded_row as usize;
                    for d in stored[start..start + row].chunks_exact(4) {
                        let z = f32::from_ne_bytes([d[0], d[1], d[2], d[3]]);
                        depth_m.push(if z > 0.0 { z } else { f32::INFINITY });
                    }
                }
            }
        }
        for buffer in buffers {
            buffer.unmap();
        }
        check(scope, "reading back")?;
        Ok(RenderedFrame {
            width_px: self.width,
            height_px: self.height,
            rgb,
            depth_m,
        })
    }
}

/// Writes the colour image of `frame` as an 8-bit RGB PNG.
pub fn save_png(frame: &RenderedFrame, path: &Path) -> Result<(), RenderError> {
    let err = |message: String| RenderError::Write {
        path: path.to_path_buf(),
        message,
    };
    let img = RgbImage::from_raw(frame.width_px, frame.height_px, frame.rgb.clone()).ok_or_else(
        || {
            err(format!(
                "rgb has {} bytes, not 3 x {} x {}",
                frame.rgb.len(),
                frame.width_px,
                frame.height_px
            ))
        },
    )?;
    img.save_with_format(path, ImageFormat::Png)
        .map_err(|e| err(e.to_string()))
}

/// Writes the depth image of `frame` as a 16-bit grey PNG in millimetres (rounded, clamped to
/// 0..=65535; infinity, where nothing was drawn, is 0).
pub fn save_depth_png(frame: &RenderedFrame, path: &Path) -> Result<(), RenderError> {
    let err = |message: String| RenderError::Write {
        path: path.to_path_buf(),
        message,
    };
    let mm: Vec<u16> = frame
        .depth_m
        .iter()
        .map(|&z| {
            if z.is_finite() {
                (f64::from(z) * 1000.0).round().clamp(0.0, 65535.0) as u16
            } else {
                0
            }
        })
        .collect();
    let img: ImageBuffer<Luma<u16>, Vec<u16>> =
        ImageBuffer::from_raw(frame.width_px, frame.height_px, mm).ok_or_else(|| {
            err(format!(
                "depth has {} values, not {} x {}",
                frame.depth_m.len(),
                frame.width_px,
                frame.height_px
            ))
        })?;
    img.save_with_format(path, ImageFormat::Png)
        .map_err(|e| err(e.to_string()))
}
