//! The GPU: adapter choice, device, the render pipelines (colour and depth, or colour only;
//! textured or flat), texture uploads and drawing.

use std::sync::Arc;

use image::RgbaImage;
use nalgebra::{Isometry3, Point3};
use wgpu::util::DeviceExt;

use super::camera::{finite_pose, isometry_matrix, outside_view, pixel_intrinsics, projection};
use super::drawable::{Anchor, RenderScene};
use super::readback::Targets;
use super::texture::mip_chain;
use super::wgpu_util::{block_on, check, COLOR_FORMAT, DEPTH_OUT_FORMAT, ZBUF_FORMAT};
use super::{CameraView, Light, RenderError, RenderedFrame};

/// At most this many scenario lights are used (the first ones); the rest are ignored.
pub const MAX_LIGHTS: usize = 4;
/// Ambient light, the same on every surface (linear, fraction of the albedo).
const AMBIENT: f32 = 0.15;
/// Diffuse (Lambert) gain of a light of intensity 1.
const DIFFUSE_GAIN: f64 = 0.55;

/// Bytes of the per-frame uniform: projection, 4 light positions, 4 light colours, ambient.
const FRAME_UNIFORM_BYTES: u64 = (16 + 4 * 4 + 4 * 4 + 4) * 4;
/// Bytes of the per-draw uniform: model-view matrix, colour, parameters.
pub(super) const DRAW_UNIFORM_BYTES: u64 = (16 + 4 + 4) * 4;

/// The headless renderer: device, queue, pipelines, and the render targets of the last size.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    draw_layout: wgpu::BindGroupLayout,
    pipelines: Pipelines,
    sampler: wgpu::Sampler,
    frame_uniform: wgpu::Buffer,
    frame_bind: wgpu::BindGroup,
    targets: Option<Targets>,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("adapter", &self.adapter_info())
            .finish_non_exhaustive()
    }
}

impl Renderer {
    /// Opens the best adapter: through Vulkan if it offers any (a discrete GPU before an
    /// integrated one, before a CPU renderer such as lavapipe), else through GL (llvmpipe).
    pub fn new() -> Result<Renderer, RenderError> {
        // Vulkan first (a GPU's driver or lavapipe); GL (llvmpipe through EGL) only when
        // Vulkan offers nothing, so EGL is not initialised needlessly.
        let adapter = [wgpu::Backends::VULKAN, wgpu::Backends::GL]
            .into_iter()
            .find_map(|backends| {
                let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
                    backends,
                    ..wgpu::InstanceDescriptor::new_without_display_handle()
                });
                block_on(instance.enumerate_adapters(backends))
                    .into_iter()
                    .min_by_key(|a| adapter_rank(&a.get_info()))
            })
            .ok_or(RenderError::NoAdapter)?;
        let info = adapter.get_info();
        let (device, queue) = block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("wmra camera"),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device {
            adapter: describe(&info),
            message: e.to_string(),
        })?;
        // Errors are caught by error scopes around every operation; log any that escape
        // instead of wgpu's default of panicking.
        device.on_uncaptured_error(Arc::new(|e| tracing::error!("wgpu: {e}")));
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let built = build_pipeline(&device);
        let frame_uniform = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame uniform"),
            size: FRAME_UNIFORM_BYTES,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let frame_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame"),
            layout: &built.frame_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: frame_uniform.as_entire_binding(),
            }],
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("repeat, trilinear"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        check(scope, "building the render pipeline")?;
        Ok(Renderer {
            device,
            queue,
            info,
            draw_layout: built.draw_layout,
            pipelines: built.pipelines,
            sampler,
            frame_uniform,
            frame_bind,
            targets: None,
        })
    }

    /// The adapter in use, e.g. `"llvmpipe (LLVM 15.0.6, 256 bits) / Mesa 22.3.6 / Vulkan"`.
    pub fn adapter_info(&self) -> String {
        describe(&self.info)
    }

    /// The device (for building scene resources).
    pub(super) fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// Uploads an sRGB image with its mipmaps; `owner` names it in errors.
    pub(super) fn upload_texture(
        &self,
        owner: &str,
        image: RgbaImage,
    ) -> Result<wgpu::TextureView, RenderError> {
        let (w, h) = image.dimensions();
        let max_px = self.device.limits().max_texture_dimension_2d;
        if w == 0 || h == 0 || w > max_px || h > max_px {
            return Err(RenderError::TextureTooLarge {
                owner: owner.to_string(),
                width_px: w,
                height_px: h,
                max_px,
            });
        }
        let levels = mip_chain(image);
        let texture = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some(owner),
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
            mip_level_count: levels.len() as u32,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8UnormSrgb,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        for (level, img) in levels.iter().enumerate() {
            let (lw, lh) = img.dimensions();
            self.queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &texture,
                    mip_level: level as u32,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                img.as_raw(),
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(4 * lw),
                    rows_per_image: Some(lh),
                },
                wgpu::Extent3d {
                    width: lw,
                    height: lh,
                    depth_or_array_layers: 1,
                },
            );
        }
        Ok(texture.create_view(&wgpu::TextureViewDescriptor::default()))
    }

    /// A uniform buffer and bind group for one drawable showing `texture`.
    pub(super) fn draw_binding(
        &self,
        label: &str,
        texture: &wgpu::TextureView,
    ) -> (wgpu::Buffer, wgpu::BindGroup) {
        let uniform = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: DRAW_UNIFORM_BYTES,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout: &self.draw_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(texture),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        });
        (uniform, bind)
    }

    /// A vertex or index buffer holding `bytes`.
    pub(super) fn buffer(
        &self,
        label: &str,
        bytes: &[u8],
        usage: wgpu::BufferUsages,
    ) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytes,
                usage,
            })
    }

    /// Renders `scene` from `view` and reads the colour and depth images back.
    ///
    /// `link_pose(name)` gives the world pose of a URDF link (`None`: not drawn);
    /// `object_pose(id)` the world pose of a graspable object's centre (`None`: not drawn).
    /// Static boxes and the floor are fixed in the world. The first [`MAX_LIGHTS`] of `lights`
    /// (world frame) light the scene, plus a constant ambient term.
    pub fn render(
        &mut self,
        scene: &RenderScene,
        link_pose: &dyn Fn(&str) -> Option<Isometry3<f64>>,
        object_pose: &dyn Fn(&str) -> Option<Isometry3<f64>>,
        view: &CameraView,
        lights: &[Light],
    ) -> Result<RenderedFrame, RenderError> {
        let poses = (link_pose, object_pose);
        self.draw(scene, poses, view, lights, Channels::ColourAndDepth)
    }

    /// As [`Renderer::render`], without the depth image (`depth_m` is empty): what a camera
    /// delivers, a tenth cheaper on a CPU renderer. The colour is the same, bit for bit.
    pub fn render_colour(
        &mut self,
        scene: &RenderScene,
        link_pose: &dyn Fn(&str) -> Option<Isometry3<f64>>,
        object_pose: &dyn Fn(&str) -> Option<Isometry3<f64>>,
        view: &CameraView,
        lights: &[Light],
    ) -> Result<RenderedFrame, RenderError> {
        let poses = (link_pose, object_pose);
        self.draw(scene, poses, view, lights, Channels::Colour)
    }

    fn draw(
        &mut self,
        scene: &RenderScene,
        (link_pose, object_pose): Poses<'_>,
        view: &CameraView,
        lights: &[Light],
        channels: Channels,
    ) -> Result<RenderedFrame, RenderError> {
        let (w, h) = (view.width_px, view.height_px);
        let k = pixel_intrinsics(view, self.device.limits().max_texture_dimension_2d)?;
        let world_to_cam = view.pose_in_world.inverse();
        let frame = frame_uniform(&projection(&k, w, h), &world_to_cam, lights)?;

        let mut visible = Vec::with_capacity(scene.drawables.len());
        for d in &scene.drawables {
            let pose = match &d.anchor {
                Anchor::World(p) => Some(*p),
                Anchor::Link { link, origin } => link_pose(link).map(|p| p * origin),
                Anchor::Object(id) => object_pose(id),
            };
            let Some(pose) = pose else { continue };
            if !finite_pose(&pose) {
                return Err(RenderError::InvalidPose {
                    what: d.name.clone(),
                    pose: pose.to_string(),
                });
            }
            let model_view = world_to_cam * pose;
            if outside_view(&model_view, d.bounds, &k, w, h) {
                continue;
            }
            let mut bytes = floats(&isometry_matrix(&model_view));
            bytes.extend(floats(&d.color));
            bytes.extend(floats(&d.params));
            visible.push((d, bytes, distance_to_bounds(&model_view, d.bounds)));
        }
        // Nearest first and the floor last, so the depth test rejects hidden fragments before
        // they are shaded (a CPU renderer's cost is mostly shading; the floor's nearest point
        // is often under the camera, and it would be drawn before all that hides it). The
        // image is the same in any order, but for exact depth ties.
        visible.sort_by(|a, b| (a.0.background.cmp(&b.0.background)).then(a.2.total_cmp(&b.2)));

        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let targets = match self.targets.take() {
            Some(t) if t.size() == (w, h) => t,
            _ => Targets::new(&self.device, w, h),
        };
        self.queue
            .write_buffer(&self.frame_uniform, 0, &floats(&frame));
        for (d, bytes, _) in &visible {
            self.queue.write_buffer(&d.uniform, 0, bytes);
        }
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("camera"),
            });
        {
            let clear = |view| wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                    store: wgpu::StoreOp::Store,
                },
            };
            let with_depth = [
                Some(clear(&targets.color_view)),
                Some(clear(&targets.depth_out_view)),
            ];
            let attachments = match channels {
                Channels::ColourAndDepth => &with_depth[..],
                Channels::Colour => &with_depth[..1],
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("camera"),
                color_attachments: attachments,
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &targets.zbuf_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.frame_bind, &[]);
            let mut bound = None;
            for (d, _, _) in &visible {
                if bound != Some(d.textured) {
                    pass.set_pipeline(self.pipelines.get(channels, d.textured));
                    bound = Some(d.textured);
                }
                pass.set_bind_group(1, &d.bind, &[]);
                pass.set_vertex_buffer(0, d.vertices.slice(..));
                pass.set_index_buffer(d.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..d.index_count, 0, 0..1);
            }
        }
        let depth = channels == Channels::ColourAndDepth;
        targets.copy_to_buffers(&mut encoder, depth);
        self.queue.submit([encoder.finish()]);
        let frame = check(scope, "drawing").and_then(|()| targets.read(&self.device, depth));
        self.targets = Some(targets);
        frame
    }
}

/// The pose lookups of [`Renderer::render`]: URDF links by name, graspable objects by id.
type Poses<'a> = (
    &'a dyn Fn(&str) -> Option<Isometry3<f64>>,
    &'a dyn Fn(&str) -> Option<Isometry3<f64>>,
);

/// Which images a render produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Channels {
    /// Colour and optical depth.
    ColourAndDepth,
    /// Colour only.
    Colour,
}

/// Distance (m) from the camera to the nearest point of a mesh's bounds (`lo`, `hi`, mesh frame)
/// posed by `model_view` (mesh frame -> optical frame); 0 with the camera inside them.
fn distance_to_bounds(model_view: &Isometry3<f64>, (lo, hi): ([f32; 3], [f32; 3])) -> f64 {
    let camera = model_view.inverse_transform_point(&Point3::origin());
    (0..3)
        .map(|i| {
            let nearest = camera[i].clamp(f64::from(lo[i]), f64::from(hi[i]));
            (camera[i] - nearest).powi(2)
        })
        .sum::<f64>()
        .sqrt()
}

/// The per-frame uniform: projection, lights in the optical frame, ambient and light count.
fn frame_uniform(
    proj: &[f32; 16],
    world_to_cam: &Isometry3<f64>,
    lights: &[Light],
) -> Result<Vec<f32>, RenderError> {
    let used = &lights[..lights.len().min(MAX_LIGHTS)];
    let mut positions = [0.0f32; 4 * MAX_LIGHTS];
    let mut colours = [0.0f32; 4 * MAX_LIGHTS];
    for (i, l) in used.iter().enumerate() {
        let ok = l.position_m.iter().chain(&l.color).all(|v| v.is_finite())
            && l.intensity.is_finite()
            && l.intensity >= 0.0;
        if !ok {
            return Err(RenderError::InvalidLight(format!(
                "light {i}: position {:?} intensity {} colour {:?} must be finite, intensity >= 0",
                l.position_m, l.intensity, l.color
            )));
        }
        let p = world_to_cam * Point3::from(l.position_m);
        positions[4 * i..4 * i + 3].copy_from_slice(&[p.x as f32, p.y as f32, p.z as f32]);
        for c in 0..3 {
            colours[4 * i + c] = (l.color[c] * l.intensity * DIFFUSE_GAIN) as f32;
        }
    }
    let mut out = proj.to_vec();
    out.extend(positions);
    out.extend(colours);
    out.extend([AMBIENT, AMBIENT, AMBIENT, used.len() as f32]);
    Ok(out)
}

/// The render pipelines: with or without the depth image, textured or flat. A flat one skips
/// the texture sample (a third of a CPU renderer's shading cost) and gives the same colour as
/// sampling the white texel of an untextured mesh.
struct Pipelines {
    depth_textured: wgpu::RenderPipeline,
    depth_flat: wgpu::RenderPipeline,
    colour_textured: wgpu::RenderPipeline,
    colour_flat: wgpu::RenderPipeline,
}

impl Pipelines {
    fn get(&self, channels: Channels, textured: bool) -> &wgpu::RenderPipeline {
        match (channels, textured) {
            (Channels::ColourAndDepth, true) => &self.depth_textured,
            (Channels::ColourAndDepth, false) => &self.depth_flat,
            (Channels::Colour, true) => &self.colour_textured,
            (Channels::Colour, false) => &self.colour_flat,
        }
    }
}

/// The pipelines and their bind group layouts.
struct Built {
    frame_layout: wgpu::BindGroupLayout,
    draw_layout: wgpu::BindGroupLayout,
    pipelines: Pipelines,
}

fn build_pipeline(device: &wgpu::Device) -> Built {
    let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("camera.wgsl"),
        source: wgpu::ShaderSource::Wgsl(include_str!("../../../../shaders/camera.wgsl").into()),
    });
    let uniform = |binding, bytes| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: wgpu::BufferSize::new(bytes),
        },
        count: None,
    };
    let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("frame"),
        entries: &[uniform(0, FRAME_UNIFORM_BYTES)],
    });
    let draw_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("draw"),
        entries: &[
            uniform(0, DRAW_UNIFORM_BYTES),
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: true },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 2,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
        ],
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("camera"),
        bind_group_layouts: &[Some(&frame_layout), Some(&draw_layout)],
        immediate_size: 0,
    });
    let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x2];
    let target = |format| {
        Some(wgpu::ColorTargetState {
            format,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        })
    };
    let pipeline = |entry_point, targets: &[Option<wgpu::ColorTargetState>]| {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(entry_point),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: super::mesh::VERTEX_BYTES,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attributes,
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode: Some(wgpu::Face::Back),
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: ZBUF_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some(entry_point),
                compilation_options: Default::default(),
                targets,
            }),
            multiview_mask: None,
            cache: None,
        })
    };
    let with_depth = [target(COLOR_FORMAT), target(DEPTH_OUT_FORMAT)];
    let pipelines = Pipelines {
        depth_textured: pipeline("fs_main", &with_depth),
        depth_flat: pipeline("fs_main_flat", &with_depth),
        colour_textured: pipeline("fs_colour", &with_depth[..1]),
        colour_flat: pipeline("fs_colour_flat", &with_depth[..1]),
    };
    Built {
        frame_layout,
        draw_layout,
        pipelines,
    }
}

/// Adapter preference within one backend: lower is better (discrete GPU first, CPU last).
fn adapter_rank(info: &wgpu::AdapterInfo) -> u8 {
    match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

fn describe(info: &wgpu::AdapterInfo) -> String {
    if info.driver_info.is_empty() {
        format!("{} / {:?}", info.name, info.backend)
    } else {
        format!("{} / {} / {:?}", info.name, info.driver_info, info.backend)
    }
}

/// f32s as native-endian bytes.
fn floats(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_ne_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Vector3};

    use super::distance_to_bounds;

    const UNIT_BOX: ([f32; 3], [f32; 3]) = ([-0.5; 3], [0.5; 3]);

    #[test]
    fn a_camera_inside_the_bounds_is_at_distance_zero() {
        let inside = Isometry3::translation(0.2, -0.1, 0.3);
        assert_eq!(distance_to_bounds(&inside, UNIT_BOX), 0.0);
    }

    #[test]
    fn the_distance_is_to_the_nearest_face_edge_or_corner() {
        // model_view maps the mesh frame into the optical frame: a box 2 m ahead of the camera
        // has the camera 2 m behind its centre, 1.5 m from its near face.
        let ahead = Isometry3::translation(0.0, 0.0, 2.0);
        assert!((distance_to_bounds(&ahead, UNIT_BOX) - 1.5).abs() < 1e-12);
        // Beyond an edge: 1 m off two faces.
        let off_edge = Isometry3::translation(-1.5, 0.0, -1.5);
        assert!((distance_to_bounds(&off_edge, UNIT_BOX) - 2f64.sqrt()).abs() < 1e-12);
        // A turned box: the camera on its local -x axis, 3 m out.
        let turned = Isometry3::new(
            Vector3::new(0.0, 3.0, 0.0),
            Vector3::z() * std::f64::consts::FRAC_PI_2,
        );
        assert!((distance_to_bounds(&turned, UNIT_BOX) - 2.5).abs() < 1e-12);
    }
}
