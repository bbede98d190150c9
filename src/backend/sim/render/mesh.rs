//! Primitive triangle meshes (box, cylinder, sphere, capsule, floor quad) built on the CPU.
//!
//! Every mesh is centred on its own origin, in metres, with outward normals and
//! counter-clockwise triangles seen from outside (the pipeline culls back faces, so the camera
//! inside its own housing sees out). Texture coordinates have v down (row 0 of an image at v = 0).

use nalgebra::Vector3;

/// Segments around a cylinder or sphere.
const SEGMENTS: u32 = 48;
/// Rings from pole to pole of a sphere.
const RINGS: u32 = 24;

/// One vertex: position (m) and unit normal in the mesh frame, texture coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Vertex {
    pub pos: [f32; 3],
    pub normal: [f32; 3],
    pub uv: [f32; 2],
}

/// Size of a [`Vertex`] in a vertex buffer (bytes).
pub(super) const VERTEX_BYTES: u64 = 32;

/// An indexed triangle list.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct MeshData {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
}

/// How a box's six faces map onto its texture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum BoxUv {
    /// Every face shows the whole texture.
    Whole,
    /// The texture is a 3 x 2 atlas; face k (+x, -x, +y, -y, +z, -z) shows cell (k % 3, k / 3).
    Atlas,
}

impl MeshData {
    /// The vertices as bytes for a vertex buffer (native-endian f32s).
    pub fn vertex_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.vertices.len() * VERTEX_BYTES as usize);
        for v in &self.vertices {
            for x in v.pos.iter().chain(&v.normal).chain(&v.uv) {
                out.extend_from_slice(&x.to_ne_bytes());
            }
        }
        out
    }

    /// The axis-aligned bounds of the vertices in the mesh frame (m): minimum and maximum
    /// corners; both at the origin for an empty mesh.
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let mut it = self.vertices.iter().map(|v| v.pos);
        let Some(first) = it.next() else {
            return ([0.0; 3], [0.0; 3]);
        };
        it.fold((first, first), |(lo, hi), p| {
            (
                std::array::from_fn(|i| lo[i].min(p[i])),
                std::array::from_fn(|i| hi[i].max(p[i])),
            )
        })
    }

    /// The indices as bytes for a u32 index buffer.
    pub fn index_bytes(&self) -> Vec<u8> {
        self.indices.iter().flat_map(|i| i.to_ne_bytes()).collect()
    }

    /// Appends `other`, moved by `offset` (m).
    fn append(&mut self, other: MeshData, offset: Vector3<f64>) {
        let base = self.vertices.len() as u32;
        let d = offset.cast::<f32>();
        self.vertices
            .extend(other.vertices.into_iter().map(|mut v| {
                v.pos = [v.pos[0] + d.x, v.pos[1] + d.y, v.pos[2] + d.z];
                v
            }));
        self.indices
            .extend(other.indices.into_iter().map(|i| i + base));
    }

    fn push(&mut self, pos: Vector3<f64>, normal: Vector3<f64>, uv: [f64; 2]) -> u32 {
        self.vertices.push(Vertex {
            pos: pos.cast::<f32>().into(),
            normal: normal.cast::<f32>().into(),
            uv: [uv[0] as f32, uv[1] as f32],
        });
        self.vertices.len() as u32 - 1
    }
}

/// A box with half edge lengths `half` (m) along its x, y, z.
pub(super) fn cuboid(half: Vector3<f64>, uv: BoxUv) -> MeshData {
    let mut m = MeshData::default();
    let faces = [
        (Vector3::x(), Vector3::z()),
        (-Vector3::x(), Vector3::z()),
        (Vector3::y(), Vector3::z()),
        (-Vector3::y(), Vector3::z()),
        (Vector3::z(), Vector3::x()),
        (-Vector3::z(), Vector3::x()),
    ];
    for (k, (n, up)) in faces.into_iter().enumerate() {
        // right x up = n, so (-r,-u), (r,-u), (r,u), (-r,u) runs counter-clockwise seen from n.
        let right = up.cross(&n);
        let c = n.component_mul(&half);
        let r = right.component_mul(&half);
        let u = up.component_mul(&half);
        let cell = |s: f64, t: f64| match uv {
            BoxUv::Whole => [s, t],
            BoxUv::Atlas => [((k % 3) as f64 + s) / 3.0, ((k / 3) as f64 + t) / 2.0],
        };
        let i0 = m.push(c - r - u, n, cell(0.0, 1.0));
        let i1 = m.push(c + r - u, n, cell(1.0, 1.0));
        let i2 = m.push(c + r + u, n, cell(1.0, 0.0));
        let i3 = m.push(c - r + u, n, cell(0.0, 0.0));
        m.indices.extend([i0, i1, i2, i0, i2, i3]);
    }
    m
}

/// A cylinder of `radius` (m) and `length` (m) along its z, centred on its origin. The side
/// wraps the texture once around (u grows counter-clockwise seen from +z, so a label reads left
/// to right from outside, v down from the top rim); each cap shows the disc inscribed in the
/// texture.
pub(super) fn cylinder(radius: f64, length: f64) -> MeshData {
    let mut m = MeshData::default();
    let h = 0.5 * length;
    let ring = |i: u32| {
        let a = std::f64::consts::TAU * f64::from(i) / f64::from(SEGMENTS);
        Vector3::new(a.cos(), a.sin(), 0.0)
    };
    for i in 0..=SEGMENTS {
        let d = ring(i);
        let u = f64::from(i) / f64::from(SEGMENTS);
        m.push(d * radius - Vector3::z() * h, d, [u, 1.0]);
        m.push(d * radius + Vector3::z() * h, d, [u, 0.0]);
    }
    for i in 0..SEGMENTS {
        let (b0, t0, b1, t1) = (2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3);
        m.indices.extend([b0, b1, t1, b0, t1, t0]);
    }
    for (z, n) in [(h, Vector3::z()), (-h, -Vector3::z())] {
        let centre = m.push(Vector3::z() * z, n, [0.5, 0.5]);
        let first = m.vertices.len() as u32;
        for i in 0..SEGMENTS {
            let d = ring(i);
            m.push(
                d * radius + Vector3::z() * z,
                n,
                [0.5 + 0.5 * d.x, 0.5 - 0.5 * d.y],
            );
        }
        for i in 0..SEGMENTS {
            let (a, b) = (first + i, first + (i + 1) % SEGMENTS);
            if z > 0.0 {
                m.indices.extend([centre, a, b]);
            } else {
                m.indices.extend([centre, b, a]);
            }
        }
    }
    m
}

/// A sphere of `radius` (m) centred on its origin.
pub(super) fn sphere(radius: f64) -> MeshData {
    let mut m = MeshData::default();
    for i in 0..=RINGS {
        let theta = std::f64::consts::PI * f64::from(i) / f64::from(RINGS);
        for j in 0..=SEGMENTS {
            let phi = std::f64::consts::TAU * f64::from(j) / f64::from(SEGMENTS);
            let n = Vector3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            );
            let uv = [
                f64::from(j) / f64::from(SEGMENTS),
                f64::from(i) / f64::from(RINGS),
            ];
            m.push(n * radius, n, uv);
        }
    }
    let row = SEGMENTS + 1;
    for i in 0..RINGS {
        for j in 0..SEGMENTS {
            let (a, b) = (i * row + j, (i + 1) * row + j);
            m.indices.extend([a, b, b + 1, a, b + 1, a + 1]);
        }
    }
    m
}

/// A capsule: a cylinder of `length` (m) along z capped by hemispheres of `radius` (m).
pub(super) fn capsule(radius: f64, length: f64) -> MeshData {
    let mut m = cylinder(radius, length);
    for z in [0.5 * length, -0.5 * length] {
        m.append(sphere(radius), Vector3::z() * z);
    }
    m
}

/// The floor: an upward-facing rectangle `size` (m, x and y) at z = 0, texture coordinates
/// 0..1 across it.
pub(super) fn floor(size: [f64; 2]) -> MeshData {
    let mut m = MeshData::default();
    let (hx, hy) = (0.5 * size[0], 0.5 * size[1]);
    let n = Vector3::z();
    let i0 = m.push(Vector3::new(-hx, -hy, 0.0), n, [0.0, 1.0]);
    let i1 = m.push(Vector3::new(hx, -hy, 0.0), n, [1.0, 1.0]);
    let i2 = m.push(Vector3::new(hx, hy, 0.0), n, [1.0, 0.0]);
    let i3 = m.push(Vector3::new(-hx, hy, 0.0), n, [0.0, 0.0]);
    m.indices.extend([i0, i1, i2, i0, i2, i3]);
    m
}
