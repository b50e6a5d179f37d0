//! What the GPU test files share.

use hfsweep::backend::gpu::Gpu;

/// The first adapter wgpu finds, with an optional memory budget. With no
/// adapter the caller skips loudly, unless HFSWEEP_REQUIRE_GPU=1 (CI), where
/// a missing adapter fails the test.
pub fn gpu(memory: Option<u64>) -> Option<Gpu> {
    match Gpu::new(None, memory) {
        Ok(g) => Some(g),
        Err(e) if std::env::var("HFSWEEP_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
            panic!("HFSWEEP_REQUIRE_GPU=1 but no GPU: {e:#}")
        }
        Err(e) => {
            eprintln!(
                "SKIPPED: no GPU adapter ({e:#}); install mesa-vulkan-drivers to run the GPU tests"
            );
            None
        }
    }
}
