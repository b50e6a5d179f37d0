//! Flush-to-zero and denormals-are-zero for the current thread (MODEL.md §7).
//!
//! Dense traces decay geometrically into subnormals, where x86 arithmetic is
//! far slower (the dense reference ran 28× slower without this, MODEL.md §7);
//! GPUs flush them, so flushing here also matches the GPU.

/// Sets FTZ and DAZ (x86-64 MXCSR bits 15 and 6) or FZ (AArch64 FPCR bit 24).
pub fn enable() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: only the MXCSR of this thread changes; it affects subnormal
    // handling, nothing Rust relies on for memory safety.
    unsafe {
        let mut csr: u32 = 0;
        std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
        csr |= (1 << 15) | (1 << 6);
        std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack));
    }
    #[cfg(target_arch = "aarch64")]
    // SAFETY: as above, for this thread's FPCR.
    unsafe {
        let mut fpcr: u64;
        std::arch::asm!("mrs {}, fpcr", out(reg) fpcr);
        fpcr |= 1 << 24;
        std::arch::asm!("msr fpcr, {}", in(reg) fpcr);
    }
}

/// A thread pool whose workers all flush subnormals.
pub fn pool() -> anyhow::Result<rayon::ThreadPool> {
    Ok(rayon::ThreadPoolBuilder::new()
        .start_handler(|_| enable())
        .build()?)
}

#[cfg(test)]
mod tests {
    #[test]
    fn subnormals_flush_to_zero() {
        std::thread::spawn(|| {
            super::enable();
            let tiny = std::hint::black_box(f32::MIN_POSITIVE);
            assert_eq!(tiny * std::hint::black_box(0.5f32), 0.0);
        })
        .join()
        .unwrap();
    }
}
