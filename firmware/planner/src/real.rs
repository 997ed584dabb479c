//! The scalar type the planner is generic over: `f32` on the MCU, `f64` on the host.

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
    /// The complementary error function 1 − erf, from `libm`.
    fn erfc(self) -> Self;
    /// The solver's default KKT tolerance for this type (see [`crate::solver`]).
    fn default_tolerance() -> Self;
    /// The tightest KKT tolerance this type can reach: a configured tolerance below it is
    /// raised to it (an f32 planner given the host's 1e-8 works at 1e-6).
    fn min_tolerance() -> Self;
    /// `true` when the value is neither NaN nor infinite.
    fn finite(self) -> bool;
}

impl Real for f64 {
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
}

impl Real for f32 {
    #[inline(always)]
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
        libm::erfcf(self)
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
}
