//! Which of OpenCV's code paths runs: OpenCV picks SIMD code for the CPU at run time (SSE4,
//! AVX2, AVX-512 versions of SIFT, colour conversion, filtering, ...), and the versions do not
//! give the same last bits. Its baseline code (the SSE2 build every x86-64 CPU runs) gives the
//! same results on every CPU (docs/determinism.md).

use super::VisionError;

/// Makes OpenCV run its baseline code on every CPU from now on, for this whole process
/// (`cv::setUseOptimized(false)`: no CPU-specific dispatch, no IPP, no OpenCL).
pub fn use_baseline_code() -> Result<(), VisionError> {
    opencv::core::set_use_optimized(false)?;
    Ok(())
}

/// Whether OpenCV picks CPU-specific code (its default), rather than its baseline code.
pub fn uses_cpu_specific_code() -> Result<bool, VisionError> {
    Ok(opencv::core::use_optimized()?)
}
