//! The scalar type the planner is generic over: `f32` on the MCU, `f64` on the host.
//!
//! Besides nalgebra's `RealField`, [`Real`] has the few operations whose `RealField` versions
//! are slow or large on the Cortex-M4F, where they matter most: the square root
//! ([`Real::root`]: the FPU's `vsqrt.f32` instead of libm's software routine) and the IEEE
//! `maxNum`/`minNum` ([`Real::fmax`], [`Real::fmin`]: two compares instead of a call to
//! `fmaxf`/`fminf`, which the M4F has no instruction for), and conversions that do not go
//! through `f64` (soft-float on the M4F).
//!
//! The ground floor: it depends on nothing in the crate. The f32 entry points of the solve and
//! the tick are the top-floor [`crate::kernel::Kernel`].

use nalgebra::RealField;

/// A floating-point scalar the planner can run on.
///
/// Everything is written once, generically; the two implementations differ only in the
/// literal conversion, `erf` (from `libm`) and the solver's default tolerances, which follow the
/// type's machine epsilon.
pub trait Real: RealField + Copy + Default + core::fmt::Debug + 'static {
    /// Converts an `f64` literal or parameter (rounding to nearest for `f32`).
    fn lit(x: f64) -> Self;
    /// Widens to `f64` (exact for both types).
    fn to_f64(self) -> f64;
    /// The error function, from `libm`.
    fn erf(self) -> Self;
    /// The complementary error function 1 − erf: `libm`'s for f64, `erfc_compact` (this
    /// module) for f32.
    fn erfc(self) -> Self;
    /// The solver's default KKT tolerance for this type (see [`crate::solver`]).
    fn default_tolerance() -> Self;
    /// The tightest KKT tolerance this type can reach: a configured tolerance below it is
    /// raised to it (an f32 planner given the host's 1e-8 works at 1e-6).
    fn min_tolerance() -> Self;
    /// `true` when the value is neither NaN nor infinite.
    fn finite(self) -> bool;
    /// The square root, correctly rounded (as `RealField::sqrt`): NaN below 0.
    fn root(self) -> Self;
    /// The larger of the two; if one is NaN, the other (IEEE 754 `maxNum`, as
    /// `RealField::max`).
    fn fmax(self, other: Self) -> Self;
    /// The smaller of the two; if one is NaN, the other (IEEE 754 `minNum`).
    fn fmin(self, other: Self) -> Self;
    /// [`Real::fmax`], the same value, compiled for flash: on the MCU a call to one shared
    /// copy (a `bl`, where the inline compares take 28 bytes), a few instructions more per
    /// use. For code that runs a few times a tick (the belief, the retreat, the tick's
    /// set-up), not inside the solver's iterations.
    #[inline(always)]
    fn fmax_outlined(self, other: Self) -> Self {
        self.fmax(other)
    }
    /// [`Real::fmin`] as [`Real::fmax_outlined`] is [`Real::fmax`].
    #[inline(always)]
    fn fmin_outlined(self, other: Self) -> Self {
        self.fmin(other)
    }
    /// An `f32` (exact for both types).
    fn from_single(x: f32) -> Self;
    /// Rounded to `f32` (to nearest).
    fn to_single(self) -> f32;
    /// Whether the solver's barrier takes Σ ln g as ln Π g (see `solver::barrier::NegLnSum`):
    /// for f32.
    const LN_OF_PRODUCT: bool;
    /// `x = m·2^e` with `|m|` in [½, 1) (libm's `frexp`).
    fn frexp(self) -> (Self, i32);
    /// A count, `n as Self` (exact below 2²⁴ in f32).
    fn from_count(n: usize) -> Self;
    /// `ms / 1000` (seconds from milliseconds), correctly rounded: in f32 without f64
    /// arithmetic up to 2²⁴ ms (4.6 h); above that within one ulp.
    fn from_millis(ms: u32) -> Self;
}

impl Real for f64 {
    const LN_OF_PRODUCT: bool = false;
    #[inline(always)]
    fn frexp(self) -> (Self, i32) {
        libm::frexp(self)
    }
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn erf(self) -> Self {
        libm::erf(self)
    }
    #[inline(always)]
    fn erfc(self) -> Self {
        libm::erfc(self)
    }
    #[inline(always)]
    fn default_tolerance() -> Self {
        1e-8
    }
    #[inline(always)]
    fn min_tolerance() -> Self {
        1e-12
    }
    #[inline(always)]
    fn finite(self) -> bool {
        self.is_finite()
    }
    #[inline(always)]
    fn root(self) -> Self {
        libm::sqrt(self)
    }
    #[inline(always)]
    fn fmax(self, other: Self) -> Self {
        self.max(other)
    }
    #[inline(always)]
    fn fmin(self, other: Self) -> Self {
        self.min(other)
    }
    #[inline(always)]
    fn from_single(x: f32) -> Self {
        f64::from(x)
    }
    #[inline(always)]
    #[allow(
        clippy::cast_possible_truncation,
        reason = "the rounding to nearest f32 is this function's contract"
    )]
    fn to_single(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn from_count(n: usize) -> Self {
        n as f64
    }
    #[inline(always)]
    fn from_millis(ms: u32) -> Self {
        f64::from(ms) / 1000.0
    }
}

/// erfc for f32 from `expf` (already in the image) and two short polynomials, instead of
/// libm's `erfcf` (908 B of flash on the M4F): the zone belief's disc quadrature and
/// [`crate::erfinv::erfinv_tail`]'s Newton steps call it.
///
/// - |x| < ½: `1 − erf(x)`, erf by its Maclaurin series `2/√π·Σ (−1)ⁿx²ⁿ⁺¹/(n!(2n + 1))` to
///   n = 6 (the first term left out is below 2·10⁻⁹ of erf there), so erfc is within about half
///   an ulp of 1 of the truth: what erf⁻¹'s Newton steps near x = 0 (ε near ½) need, as libm's
///   `1 − (x + x·P(x²))` does.
/// - |x| ≥ ½: the Chebyshev fit of Press et al., *Numerical Recipes* (2nd ed., §6.2, `erfcc`),
///   `erfc(z) ≈ t·exp(−z² − 1.26551223 + t·P(t))`, `t = 1/(1 + z/2)`, P of degree 8, whose
///   fractional error is below 1.2·10⁻⁷ everywhere; `erfc(−z) = 2 − erfc(z)`. Evaluated in
///   f32 the exponent's rounding dominates in the tail: its absolute error is an ulp of z², so
///   the relative error grows with z² as in any f32 `exp(−z²)` (the quadrature's own
///   E(s) = e^(−s²/2) has the same).
///
/// The test `erfc_compact_has_f32_relative_accuracy`, against f64 libm at the same input: below
/// 2·10⁻⁶ on [−4, 4] (measured 1.8·10⁻⁶, at 3.96), below 10⁻⁵ on [4, 9] (9.2·10⁻⁶; erfc(9)
/// ≈ 4·10⁻³⁷, near f32's normal floor); erfinv_tail's f32 test holds it to 3·10⁻⁷.
pub fn erfc_compact(x: f32) -> f32 {
    let z = x.abs();
    if z < 0.5 {
        // 2/√π·(1/9360, −1/1320, 1/216, −1/42, 1/10, −1/3, 1), the innermost first.
        const S: [f32; 7] = [
            1.205_533_8e-4,
            -8.548_327e-4,
            5.223_977_4e-3,
            -2.686_617_1e-2,
            1.128_379_2e-1,
            -3.761_264e-1,
            core::f32::consts::FRAC_2_SQRT_PI,
        ];
        let x2 = x * x;
        let mut erf = 0.0f32;
        for c in S {
            erf = erf * x2 + c;
        }
        return 1.0 - erf * x;
    }
    #[allow(
        clippy::excessive_precision,
        reason = "the coefficients as published; the literal rounds them to f32"
    )]
    const P: [f32; 9] = [
        0.170_872_77,
        -0.822_152_23,
        1.488_515_87,
        -1.135_203_98,
        0.278_868_07,
        -0.186_288_06,
        0.096_784_18,
        0.374_091_96,
        1.000_023_68,
    ];
    let t = 1.0 / (1.0 + 0.5 * z);
    let mut poly = 0.0f32;
    for c in P {
        poly = poly * t + c;
    }
    #[allow(
        clippy::excessive_precision,
        reason = "the coefficient as published; the literal rounds it to f32"
    )]
    let tail = t * libm::expf(-z * z - 1.265_512_23 + t * poly);
    if x >= 0.0 {
        tail
    } else {
        2.0 - tail
    }
}

impl Real for f32 {
    const LN_OF_PRODUCT: bool = true;
    #[inline(always)]
    fn frexp(self) -> (Self, i32) {
        libm::frexpf(self)
    }
    #[inline(always)]
    #[allow(
        clippy::cast_possible_truncation,
        reason = "the rounding to nearest f32 is this function's contract"
    )]
    fn lit(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn erf(self) -> Self {
        libm::erff(self)
    }
    #[inline(always)]
    fn erfc(self) -> Self {
        erfc_compact(self)
    }
    #[inline(always)]
    fn default_tolerance() -> Self {
        1e-6
    }
    #[inline(always)]
    fn min_tolerance() -> Self {
        1e-6
    }
    #[inline(always)]
    fn finite(self) -> bool {
        self.is_finite()
    }
    #[inline(always)]
    fn root(self) -> Self {
        sqrt_f32(self)
    }
    #[inline(always)]
    fn fmax(self, other: Self) -> Self {
        // maxNum as libm's fmaxf computes it (NaN only if both are).
        if self.is_nan() || self < other {
            other
        } else {
            self
        }
    }
    #[inline(always)]
    fn fmin(self, other: Self) -> Self {
        if self.is_nan() || other < self {
            other
        } else {
            self
        }
    }
    #[inline(always)]
    fn fmax_outlined(self, other: Self) -> Self {
        max_num_f32(self, other)
    }
    #[inline(always)]
    fn fmin_outlined(self, other: Self) -> Self {
        min_num_f32(self, other)
    }
    #[inline(always)]
    fn from_single(x: f32) -> Self {
        x
    }
    #[inline(always)]
    fn to_single(self) -> f32 {
        self
    }
    #[inline(always)]
    fn from_count(n: usize) -> Self {
        n as f32
    }
    #[inline(always)]
    fn from_millis(ms: u32) -> Self {
        if ms < 1 << 24 {
            // Both operands exact and one correctly rounded division: the same value as
            // rounding the f64 quotient (53 ≥ 2·24 + 2 bits, so that double rounding is exact).
            ms as f32 / 1000.0
        } else {
            (ms / 1000) as f32 + (ms % 1000) as f32 / 1000.0
        }
    }
}

/// ‖v‖ by [`Real::root`]. nalgebra's `norm` is `norm_squared()` and `RealField::sqrt`, which
/// without std is libm's software `sqrtf` on the MCU (480 bytes of flash for its code and
/// table): the same value (both square roots are correctly rounded), from the FPU.
#[inline(always)]
pub(crate) fn norm<F: Real>(v: &nalgebra::Vector2<F>) -> F {
    v.norm_squared().root()
}

/// `vsqrt.f32` on an ARM core with an FPU (thumbv7em-none-eabihf), where libm's `sqrtf`
/// (which `RealField::sqrt` calls without std) runs about a hundred instructions and takes
/// 480 bytes of flash. Both are correctly rounded, so the results are the same.
///
/// Rust exposes the FPU's register class to `asm!` only with the `vfp2` target feature, which
/// would also enable f64 instructions the M4F lacks. So the instruction is a function of its
/// own ([`vsqrt`], two instructions), called with the hard-float ABI, which passes and returns
/// an f32 in `s0`: a call site is a `bl` and at most a move in and out. Inline, with the
/// operands through core registers and `s0` saved and restored, each of the planner's ~60
/// square roots took 28 bytes (1.1 KB more flash in all) and 7 instructions instead of 4
/// (docs/PERFORMANCE.md, "The zone belief (issue #13)").
#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[inline(always)]
fn sqrt_f32(x: f32) -> f32 {
    vsqrt(x)
}

/// `√x`, correctly rounded, by the FPU ([`sqrt_f32`]): `s0` in, `s0` out (AAPCS-VFP).
#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[unsafe(naked)]
#[allow(unsafe_code)]
extern "C" fn vsqrt(x: f32) -> f32 {
    // No prologue: the argument and the result are s0, and nothing else is touched. A naked
    // function's body is assembled without the target's FPU, hence the directive (the
    // Cortex-M4F's single-precision FPU, what the target has).
    core::arch::naked_asm!(".fpu fpv4-sp-d16", "vsqrt.f32 s0, s0", "bx lr")
}

/// [`Real::fmax_outlined`] off the MCU: [`Real::fmax`].
#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
#[inline(always)]
fn max_num_f32(a: f32, b: f32) -> f32 {
    a.fmax(b)
}

/// [`Real::fmin_outlined`] off the MCU: [`Real::fmin`].
#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
#[inline(always)]
fn min_num_f32(a: f32, b: f32) -> f32 {
    a.fmin(b)
}

/// [`Real::fmax_outlined`] on the FPU, a function of its own like [`vsqrt`]: [`Real::fmax`]'s
/// value (IEEE maxNum; the M4F has no `vmaxnm`, so it takes two compares, 28 bytes inline).
/// `b` NaN: `a`; else `b` if `a < b` or `a` is NaN (`lt` after `vcmp` is "less or
/// unordered"); else `a`. All of the planner's ~70 uses as calls: −1.3 KB of flash but +3.3 %
/// instructions per fig3 tick (the solver's), so only the cold ones call it.
#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[unsafe(naked)]
#[allow(unsafe_code)]
extern "C" fn max_num_f32(a: f32, b: f32) -> f32 {
    core::arch::naked_asm!(
        ".fpu fpv4-sp-d16",
        "vcmp.f32 s1, s1",
        "vmrs APSR_nzcv, fpscr",
        "it vs",
        "bxvs lr",
        "vcmp.f32 s0, s1",
        "vmrs APSR_nzcv, fpscr",
        "it lt",
        "vmovlt.f32 s0, s1",
        "bx lr",
    )
}

/// IEEE minNum, as [`max_num_f32`]: `b` if `a > b` or `a` is NaN (`hi`: "greater or
/// unordered").
#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[unsafe(naked)]
#[allow(unsafe_code)]
extern "C" fn min_num_f32(a: f32, b: f32) -> f32 {
    core::arch::naked_asm!(
        ".fpu fpv4-sp-d16",
        "vcmp.f32 s1, s1",
        "vmrs APSR_nzcv, fpscr",
        "it vs",
        "bxvs lr",
        "vcmp.f32 s0, s1",
        "vmrs APSR_nzcv, fpscr",
        "it hi",
        "vmovhi.f32 s0, s1",
        "bx lr",
    )
}

#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
#[inline(always)]
fn sqrt_f32(x: f32) -> f32 {
    libm::sqrtf(x)
}

#[cfg(test)]
#[allow(
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    reason = "the f32 operations must equal their definitions (max_num, the rounded f64 quotient) exactly"
)]
mod tests {
    use super::*;

    #[test]
    fn erfc_compact_has_f32_relative_accuracy() {
        // (interval, bound): beyond 4 the bound is z²'s rounding in f32 (the function's doc).
        for (from, to, bound) in [(-4.0f32, 4.0f32, 2e-6), (4.0, 9.0, 1e-5)] {
            let mut worst = (0.0f64, 0.0f32);
            for k in 0..=5_000u16 {
                let x = from + (to - from) * f32::from(k) / 5_000.0;
                // Against erfc at the f32 input itself: its rounding is not the function's.
                let exact = libm::erfc(f64::from(x));
                let error = ((f64::from(erfc_compact(x)) - exact) / exact).abs();
                if !(error <= worst.0) {
                    worst = (error, x);
                }
            }
            assert!(
                worst.0 <= bound,
                "relative error {:e} at {}",
                worst.0,
                worst.1
            );
        }
    }

    #[test]
    fn fmax_and_fmin_are_max_num_and_min_num() {
        let nan = f32::NAN;
        for (a, b) in [
            (1.0f32, 2.0),
            (2.0, 1.0),
            (-0.5, 0.5),
            (3.0, 3.0),
            (1.0, nan),
            (nan, 1.0),
        ] {
            assert_eq!(a.fmax(b), a.max(b), "max {a} {b}");
            assert_eq!(a.fmin(b), a.min(b), "min {a} {b}");
            assert_eq!(a.fmax_outlined(b), a.max(b), "outlined max {a} {b}");
            assert_eq!(a.fmin_outlined(b), a.min(b), "outlined min {a} {b}");
        }
        assert!(nan.fmax(nan).is_nan() && nan.fmin(nan).is_nan());
    }

    #[test]
    fn from_millis_matches_the_f64_quotient_rounded() {
        let mut ms = 0u32;
        while ms < 1 << 24 {
            assert_eq!(
                f32::from_millis(ms),
                (f64::from(ms) / 1000.0) as f32,
                "{ms}"
            );
            ms += 997;
        }
        for ms in [(1 << 24) - 1, 1 << 24, 123_456_789, u32::MAX] {
            let want = f64::from(ms) / 1000.0;
            let got = f64::from(f32::from_millis(ms));
            assert!((got - want).abs() <= want * f64::from(f32::EPSILON), "{ms}");
        }
    }
}
