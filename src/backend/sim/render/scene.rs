//! Everything drawable: the floor, the static boxes, the graspable objects and the robot's URDF
//! visuals, as GPU meshes with their colours and textures.

use std::path::Path;

use nalgebra::{Isometry3, Vector3};
use rapier3d_urdf::urdf_rs;

use super::drawable::{Anchor, Drawable, RenderScene};
use super::mesh::{self, BoxUv, MeshData};
use super::texture::{self, FLOOR_TILE_M};
use super::wgpu_util::check;
use super::{RenderError, Renderer, Scenario};
use crate::backend::sim::scene::{ObjectShape, Texture};
use crate::model::{data, urdf_pose, RobotModel};

/// Colour of a URDF visual without a material colour (linear RGB).
const DEFAULT_LINK_COLOR: [f32; 3] = [0.6, 0.6, 0.6];

impl RenderScene {
    /// Builds the drawables of `scenario` and `model` on `renderer`'s device:
    ///
    /// - the floor, `scenario.floor.size_m` at z = 0, tiled with a subtle 0.6 m stone pattern;
    /// - every box of [`Scenario::static_boxes`] in its colour;
    /// - every graspable object (box or cylinder) with its label: `Texture::Pattern { seed }`
    ///   is [`label_texture`](super::label_texture)`(seed)`, `Texture::File { path }` a PNG
    ///   resolved relative to `base_dir` (the scenario file's directory). A box shows one cell
    ///   of a 3 x 2 split of the image on each face; a cylinder wraps it around its side;
    /// - every `<visual>` of every URDF link (box, cylinder along its local z, sphere, capsule)
    ///   at its `<origin>`, coloured by its material (inline, or by name from
    ///   `model.urdf.materials`). Mesh geometry is an error.
    pub fn new(
        renderer: &Renderer,
        model: &RobotModel,
        scenario: &Scenario,
        base_dir: &Path,
    ) -> Result<RenderScene, RenderError> {
        let scope = renderer
            .device()
            .push_error_scope(wgpu::ErrorFilter::Validation);
        let mut b = Builder {
            renderer,
            white: renderer.upload_texture("white", texture::white())?,
            drawables: Vec::new(),
        };
        let floor_tex = renderer.upload_texture("floor", texture::floor_texture())?;
        let [fx, fy] = scenario.floor.size_m;
        b.add(
            "floor".into(),
            Anchor::World(Isometry3::identity()),
            &mesh::floor(scenario.floor.size_m),
            [1.0; 3],
            Some(&floor_tex),
            [
                (fx / FLOOR_TILE_M) as f32,
                (fy / FLOOR_TILE_M) as f32,
                0.1,
                16.0,
            ],
        )
        .background = true;
        for sb in scenario.static_boxes() {
            b.add(
                sb.id.clone(),
                Anchor::World(sb.pose),
                &mesh::cuboid(sb.half_extents_m, BoxUv::Whole),
                sb.color.map(|c| c as f32),
                None,
                [1.0, 1.0, 0.15, 16.0],
            );
        }
        for o in &scenario.objects {
            let image = match &o.texture {
                Texture::Pattern { seed } => texture::label_texture(*seed),
                Texture::File { path } => {
                    let full = base_dir.join(path);
                    let texture_error = |message: String| RenderError::TextureFile {
                        object: o.id.clone(),
                        path: full.clone(),
                        message,
                    };
                    let (bytes, _) = data::read(&full).map_err(|e| texture_error(e.to_string()))?;
                    image::load_from_memory(&bytes)
                        .map_err(|e| texture_error(e.to_string()))?
                        .to_rgba8()
                }
            };
            let tex = renderer.upload_texture(&o.id, image)?;
            let mesh = match o.shape {
                ObjectShape::Box { size_m } => {
                    mesh::cuboid(Vector3::from(size_m) * 0.5, BoxUv::Atlas)
                }
                ObjectShape::Cylinder { radius_m, height_m } => mesh::cylinder(radius_m, height_m),
            };
            b.add(
                format!("object {}", o.id),
                Anchor::Object(o.id.clone()),
                &mesh,
                [1.0; 3],
                Some(&tex),
                [1.0, 1.0, 0.3, 32.0],
            );
        }
        for link in &model.urdf.links {
            for (i, v) in link.visual.iter().enumerate() {
                let mesh = visual_mesh(&link.name, &v.geometry)?;
                let color = visual_color(v, &model.urdf.materials);
                b.add(
                    format!("link {} visual {i}", link.name),
                    Anchor::Link {
                        link: link.name.clone(),
                        origin: urdf_pose(&v.origin),
                    },
                    &mesh,
                    color,
                    None,
                    [1.0, 1.0, 0.4, 48.0],
                );
            }
        }
        let drawables = b.drawables;
        check(scope, "building the scene")?;
        Ok(RenderScene { drawables })
    }
}

/// Accumulates drawables on one renderer.
struct Builder<'a> {
    renderer: &'a Renderer,
    white: wgpu::TextureView,
    drawables: Vec<Drawable>,
}

impl Builder<'_> {
    fn add(
        &mut self,
        name: String,
        anchor: Anchor,
        mesh: &MeshData,
        color: [f32; 3],
        texture: Option<&wgpu::TextureView>,
        params: [f32; 4],
    ) -> &mut Drawable {
        let r = self.renderer;
        let vertices = r.buffer(&name, &mesh.vertex_bytes(), wgpu::BufferUsages::VERTEX);
        let indices = r.buffer(&name, &mesh.index_bytes(), wgpu::BufferUsages::INDEX);
        let (uniform, bind) = r.draw_binding(&name, texture.unwrap_or(&self.white));
        self.drawables.push(Drawable {
            name,
            anchor,
            bounds: mesh.bounds(),
            color: [color[0], color[1], color[2], 1.0],
            background: false,
            textured: texture.is_some(),
            params,
            vertices,
            indices,
            index_count: mesh.indices.len() as u32,
            uniform,
            bind,
        });
        let last = self.drawables.len() - 1;
        &mut self.drawables[last]
    }
}

/// The mesh of one URDF visual geometry, in the visual's frame.
fn visual_mesh(link: &str, g: &urdf_rs::Geometry) -> Result<MeshData, RenderError> {
    let bad = |geometry: String| RenderError::UnsupportedGeometry {
        link: link.to_string(),
        geometry,
    };
    let positive = |what: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(bad(format!("{what} {v} (must be finite and > 0)")))
        }
    };
    match g {
        urdf_rs::Geometry::Box { size } => {
            let s = size.0;
            for v in s {
                positive("box size", v)?;
            }
            Ok(mesh::cuboid(Vector3::from(s) * 0.5, BoxUv::Whole))
        }
        urdf_rs::Geometry::Cylinder { radius, length } => Ok(mesh::cylinder(
            positive("cylinder radius", *radius)?,
            positive("cylinder length", *length)?,
        )),
        urdf_rs::Geometry::Sphere { radius } => {
            Ok(mesh::sphere(positive("sphere radius", *radius)?))
        }
        urdf_rs::Geometry::Capsule { radius, length } => Ok(mesh::capsule(
            positive("capsule radius", *radius)?,
            positive("capsule length", *length)?,
        )),
        urdf_rs::Geometry::Mesh { filename, .. } => Err(bad(format!("mesh `{filename}`"))),
    }
}

/// A visual's colour: its inline material colour, else the robot-level material of that name.
fn visual_color(v: &urdf_rs::Visual, materials: &[urdf_rs::Material]) -> [f32; 3] {
    let Some(m) = &v.material else {
        return DEFAULT_LINK_COLOR;
    };
    let colour = m.color.as_ref().or_else(|| {
        materials
            .iter()
            .find(|r| r.name == m.name)
            .and_then(|r| r.color.as_ref())
    });
    match colour {
        Some(c) if c.rgba.0[..3].iter().all(|x| x.is_finite()) => {
            std::array::from_fn(|i| c.rgba.0[i].clamp(0.0, 1.0) as f32)
        }
        _ => DEFAULT_LINK_COLOR,
    }
}
