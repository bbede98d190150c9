//! What the renderer draws: the drawables of a scene on the GPU and where each one's pose
//! comes from (built by `scene.rs`, drawn by `gpu.rs`).

use nalgebra::Isometry3;

/// Where a drawable's pose comes from at render time.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Anchor {
    /// Fixed in the world (floor, walls, furniture, obstacles).
    World(Isometry3<f64>),
    /// A URDF visual: the link's world pose times the visual's origin.
    Link {
        link: String,
        origin: Isometry3<f64>,
    },
    /// A graspable object, posed at its centre.
    Object(String),
}

/// One mesh on the GPU with its material.
pub(super) struct Drawable {
    /// Names it in errors: `floor`, a static box's id, `object <id>`, `link <name>`.
    pub name: String,
    pub anchor: Anchor,
    /// Axis-aligned bounds of the mesh in its own frame (m): minimum and maximum corners.
    pub bounds: ([f32; 3], [f32; 3]),
    /// Linear RGB albedo (multiplies the texture) and 1.
    pub color: [f32; 4],
    /// Drawn after everything else (the floor: nothing in the scene is behind it), so that
    /// what stands on it hides its fragments before they are shaded.
    pub background: bool,
    /// Whether it has a texture; untextured meshes are drawn without sampling one (their
    /// bind group holds a white texel, which would multiply the albedo by exactly 1).
    pub textured: bool,
    /// Texture-coordinate scale (x, y), specular strength, Blinn-Phong exponent (a whole number
    /// below 64: the shader's `whole_pow` takes its low 6 bits).
    pub params: [f32; 4],
    pub vertices: wgpu::Buffer,
    pub indices: wgpu::Buffer,
    pub index_count: u32,
    pub uniform: wgpu::Buffer,
    pub bind: wgpu::BindGroup,
}

/// The CPU description and GPU resources of everything a camera can see in one scenario with
/// one robot. Poses of the robot's links and of the objects are given at each render.
pub struct RenderScene {
    pub(super) drawables: Vec<Drawable>,
}

impl std::fmt::Debug for RenderScene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = self.drawables.iter().map(|d| d.name.as_str()).collect();
        f.debug_struct("RenderScene")
            .field("drawables", &names)
            .finish()
    }
}
