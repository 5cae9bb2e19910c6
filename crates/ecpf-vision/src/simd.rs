//! Wider vector instructions for the hot loops, chosen when the program runs.
//!
//! The crate is built for the baseline of its target (SSE2 on x86-64), so that one binary
//! runs everywhere. [`avx2_dispatch!`] defines a function that calls an `#[inline(always)]`
//! kernel through a copy of itself compiled with AVX2 enabled, when the running CPU has it:
//! there the auto-vectoriser may use 256-bit registers for the fixed-lane loops (eq. 11 and
//! its lower bound). FMA is not enabled, and Rust never contracts a multiply and an add on
//! its own, so every lane does the same IEEE operations in the same order: results are
//! bit-identical with and without AVX2, which a unit test of eq. (11)'s two builds checks
//! (`shape_context::distance`).

/// `avx2_dispatch!(fn name(arg: Type, …) -> Ret = kernel;)` defines `fn name` that calls
/// `kernel(arg, …)`, through an AVX2 build of it where the CPU supports AVX2. `kernel` must be
/// `#[inline(always)]` (and so must what it calls in its hot loop), or the AVX2 copy is only
/// a call into the baseline build.
macro_rules! avx2_dispatch {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $kernel:path;) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                #[target_feature(enable = "avx2")]
                fn with_avx2($($arg: $ty),*) $(-> $ret)? {
                    $kernel($($arg),*)
                }
                // SAFETY: `with_avx2` requires only AVX2, which the running CPU was just
                // found to support; its body is safe code.
                #[allow(unsafe_code)]
                return unsafe { with_avx2($($arg),*) };
            }
            $kernel($($arg),*)
        }
    };
}
pub(crate) use avx2_dispatch;
