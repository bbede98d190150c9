//! Errors of the camera renderer.

use std::path::PathBuf;

/// Why rendering (or setting it up) failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No Vulkan or GL adapter: neither a GPU driver nor Mesa's CPU drivers are installed.
    #[error(
        "no GPU adapter found through Vulkan or GL: run `scripts/setup.sh` or \
         `apt-get install mesa-vulkan-drivers libegl1 libegl-mesa0 libgl1-mesa-dri`"
    )]
    NoAdapter,
    /// The adapter refused to create a device.
    #[error("creating a device on adapter `{adapter}` failed: {message}")]
    Device {
        /// The adapter, as [`Renderer::adapter_info`](super::Renderer::adapter_info) names it.
        adapter: String,
        /// What wgpu said.
        message: String,
    },
    /// wgpu reported an error while building GPU resources, drawing or reading back.
    #[error("GPU error while {stage}: {message}")]
    Gpu {
        /// What the renderer was doing.
        stage: &'static str,
        /// What wgpu said.
        message: String,
    },
    /// The camera view cannot be rendered (size zero or too large, intrinsics not finite...).
    #[error("invalid camera view: {0}")]
    InvalidView(String),
    /// A scenario light has a non-finite position or colour, or a negative intensity.
    #[error("invalid light: {0}")]
    InvalidLight(String),
    /// A pose returned by a pose callback is not finite.
    #[error("pose of {what} is not finite: {pose}")]
    InvalidPose {
        /// Which link or object.
        what: String,
        /// The offending pose.
        pose: String,
    },
    /// A URDF visual has a geometry the renderer does not draw (meshes).
    #[error("URDF link `{link}`: visual geometry {geometry} is not supported (box, cylinder, sphere and capsule are)")]
    UnsupportedGeometry {
        /// The link.
        link: String,
        /// The geometry, e.g. `mesh "arm.stl"`.
        geometry: String,
    },
    /// A texture image of a graspable object could not be read.
    #[error("texture of object `{object}`: cannot read `{path}`: {message}")]
    TextureFile {
        /// Id of the object.
        object: String,
        /// The resolved path of the image.
        path: PathBuf,
        /// What the image decoder said.
        message: String,
    },
    /// A texture is larger than the device allows.
    #[error("texture of `{owner}` is {width_px}x{height_px} px; this device allows at most {max_px} px a side")]
    TextureTooLarge {
        /// The object or surface it belongs to.
        owner: String,
        /// Its width (px).
        width_px: u32,
        /// Its height (px).
        height_px: u32,
        /// The device's limit (px).
        max_px: u32,
    },
    /// Writing an image file failed.
    #[error("writing `{path}`: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the encoder or file system said.
        message: String,
    },
}
