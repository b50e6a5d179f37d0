//! The multiply-adds the shaders write as `a * b + c`, which WGSL lets a
//! driver contract into one fused operation rounded once (naga marks none
//! NoContraction, and NVIDIA's compilers fuse). Rust never fuses, and the
//! model's mirrors of those sites are the plain `a * b + c`. A build with
//! the `fused` feature can fuse them instead on a thread inside [`within`],
//! so that `hfsweep check --fused` steps the fast CPU backend as such a
//! driver would and judges it against the (unfused) reference with the
//! usual tolerances. In other builds [`on`] is the constant `false`, so
//! the sites cost nothing.

#[cfg(feature = "fused")]
thread_local! {
    static FUSED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Whether this thread's multiply-adds are fused.
#[inline(always)]
pub fn on() -> bool {
    #[cfg(feature = "fused")]
    return FUSED.with(std::cell::Cell::get);
    #[cfg(not(feature = "fused"))]
    return false;
}

/// a·b + c, fused inside [`within`].
#[inline(always)]
pub fn mad(a: f32, b: f32, c: f32) -> f32 {
    if on() {
        mad_as::<true>(a, b, c)
    } else {
        mad_as::<false>(a, b, c)
    }
}

/// a·b + c, fused when `F`: for loops that decide once, outside.
#[inline(always)]
pub fn mad_as<const F: bool>(a: f32, b: f32, c: f32) -> f32 {
    if F {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// `f`, with this thread's multiply-adds fused while it runs.
#[cfg(feature = "fused")]
pub fn within<T>(f: impl FnOnce() -> T) -> T {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            FUSED.with(|c| c.set(self.0));
        }
    }
    let _restore = Restore(FUSED.with(|c| c.replace(true)));
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (1 + 2⁻¹²)² = 1 + 2⁻¹¹ + 2⁻²⁴: the product alone rounds the 2⁻²⁴ away.
    fn operands() -> (f32, f32, f32) {
        let a = 1.0 + f32::powi(2.0, -12);
        (a, a, -(1.0 + f32::powi(2.0, -11)))
    }

    #[test]
    fn a_multiply_add_is_plain_unless_fused() {
        let (a, b, c) = operands();
        assert!(!on());
        assert_eq!(mad(a, b, c), 0.0);
        assert_eq!(mad_as::<false>(a, b, c), 0.0);
        assert_eq!(mad_as::<true>(a, b, c), f32::powi(2.0, -24));
    }

    #[cfg(feature = "fused")]
    #[test]
    fn within_fuses_this_thread_only_while_it_runs() {
        let (a, b, c) = operands();
        assert_eq!(within(|| mad(a, b, c)), f32::powi(2.0, -24));
        assert!(within(on) && !on());
        assert!(!within(|| std::thread::spawn(on).join().unwrap()));
        // A panic inside leaves the thread unfused.
        let _ = std::panic::catch_unwind(|| within(|| panic!("inside")));
        assert!(!on());
    }
}
