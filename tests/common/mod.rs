//! Helpers shared by the GPU tests.

use stereoservo::render::GpuContext;

/// The GPU context, or `None` with a clear message when this machine has no
/// adapter. Under `CI=true` a missing adapter fails the test instead: CI
/// machines have Mesa's llvmpipe, so its absence is a broken setup.
pub fn gpu() -> Option<GpuContext> {
    match GpuContext::new() {
        Ok(ctx) => Some(ctx),
        Err(e) if std::env::var("CI").as_deref() == Ok("true") => panic!("CI=true and no GPU adapter: {e}"),
        Err(e) => {
            eprintln!("GPU TEST NOT RUN: {e}");
            None
        }
    }
}
