//! The wgpu pieces the renderer, its read-back targets and its scene share: the target
//! formats, error scopes and blocking on wgpu's futures.

use std::future::Future;
use std::pin::pin;
use std::task::{Context, Poll, Waker};

use super::RenderError;

/// Colour target format: sRGB-encoded bytes, which the shader encodes itself (a CPU renderer's
/// encoding into an `Rgba8UnormSrgb` target depends on the CPU: shaders/camera.wgsl).
pub(super) const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Target holding the optical-frame depth z (m) written by the fragment shader.
pub(super) const DEPTH_OUT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
/// The depth buffer of the depth test.
pub(super) const ZBUF_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Pops an error scope, turning a captured wgpu error into a [`RenderError::Gpu`].
pub(super) fn check(scope: wgpu::ErrorScopeGuard, stage: &'static str) -> Result<(), RenderError> {
    match block_on(scope.pop()) {
        None => Ok(()),
        Some(e) => Err(RenderError::Gpu {
            stage,
            message: e.to_string(),
        }),
    }
}

/// Drives a future to completion on this thread. wgpu's native futures are ready at once or
/// after a device poll, so a no-op waker and a yielding loop suffice.
pub(super) fn block_on<F: Future>(future: F) -> F::Output {
    let mut future = pin!(future);
    let mut cx = Context::from_waker(Waker::noop());
    loop {
        if let Poll::Ready(out) = future.as_mut().poll(&mut cx) {
            return out;
        }
        std::thread::yield_now();
    }
}
