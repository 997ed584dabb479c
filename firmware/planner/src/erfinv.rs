//! The inverse error function, for no_std.
//!
//! Used once per zone when a Config is applied (`risk::ZoneSet`) to turn ε into the margin
//! factor of Lemma 2 (eq. 9): `erf⁻¹(1 − 2ε₁)` for sensing zones (eq. 11), `erf⁻¹(2ε₂ − 1)`
//! for communication zones (eq. 13), both through the tail form [`erfinv_tail`] in the
//! planner's scalar type; [`erfinv`] is the f64 reference it is tested against.
//!
//! Method: M. Giles, "Approximating the erfinv function" (GPU Gems / 2010), single-precision
//! polynomial as the starting point (relative error ≈ 3e-7), then two Newton steps on
//! `erf(x) − y = 0` using `libm::erf`, each of which squares the relative error. The result is
//! accurate to a few ulp of `f64` for |y| ≤ 1 − 1e-15, far below the 1e-7 the planner needs.

use crate::Real;

/// `erf⁻¹(y)` for `y ∈ (−1, 1)`. Returns ±∞ at ±1 and NaN outside [−1, 1] or for NaN.
#[allow(
    clippy::float_cmp,
    reason = "y = ±1 exactly are the poles, where erf⁻¹ is ±∞; any other y is finite"
)]
pub fn erfinv(y: f64) -> f64 {
    if y.is_nan() || !(-1.0..=1.0).contains(&y) {
        return f64::NAN;
    }
    if y == 1.0 {
        return f64::INFINITY;
    }
    if y == -1.0 {
        return f64::NEG_INFINITY;
    }
    let mut x = giles(y);
    // Newton on erf(x) = y: x ← x − (erf(x) − y) / (2/√π · e^(−x²)).
    const TWO_OVER_SQRT_PI: f64 = core::f64::consts::FRAC_2_SQRT_PI;
    for _ in 0..2 {
        let err = libm::erf(x) - y;
        let slope = TWO_OVER_SQRT_PI * libm::exp(-x * x);
        if slope == 0.0 {
            break;
        }
        x -= err / slope;
    }
    x
}

/// `erf⁻¹(1 − t)` for a tail `t ∈ (0, 2)`, in the planner's scalar type.
///
/// The planner needs `erf⁻¹(1 − 2ε₁)` and `erf⁻¹(2ε₂ − 1) = erf⁻¹(1 − 2(1 − ε₂))`; forming
/// `1 − 2ε` first would round it to 1 in f32 for ε below 3·10⁻⁸. Working from the tail keeps
/// full relative precision: Giles' polynomial in `w = −ln(t·(2 − t))`, then two Newton steps on
/// `erfc(x) = t`. In f64 it agrees with [`erfinv`] to a few ulp; in f32 to the type's rounding
/// (≤ 3·10⁻⁷ relative, tested), so an f32 planner needs no f64 arithmetic for it.
pub fn erfinv_tail<F: Real>(t: F) -> F {
    let two = F::lit(2.0);
    if !(t > F::zero() && t < two) {
        return if t == F::zero() {
            F::lit(f64::INFINITY)
        } else if t == two {
            F::lit(f64::NEG_INFINITY)
        } else {
            F::lit(f64::NAN)
        };
    }
    let y = F::one() - t;
    let w = -(t * (two - t)).ln();
    let p = if w < F::lit(5.0) {
        let w = w - F::lit(2.5);
        let mut p = F::lit(2.810_226_36e-08);
        // Converted before the loop, so that the conversions fold at compile time (in f32 a
        // loop over f64 literals would convert them at run time, in software).
        for c in [
            F::lit(3.432_739_39e-07),
            F::lit(-3.523_387_7e-06),
            F::lit(-4.391_506_54e-06),
            F::lit(0.000_218_580_87),
            F::lit(-0.001_253_725_03),
            F::lit(-0.004_177_681_64),
            F::lit(0.246_640_727),
            F::lit(1.501_409_41),
        ] {
            p = c + p * w;
        }
        p
    } else {
        let w = w.root() - F::lit(3.0);
        let mut p = F::lit(-0.000_200_214_257);
        for c in [
            F::lit(0.000_100_950_558),
            F::lit(0.001_349_343_22),
            F::lit(-0.003_673_428_44),
            F::lit(0.005_739_507_73),
            F::lit(-0.007_622_461_3),
            F::lit(0.009_438_870_47),
            F::lit(1.001_674_06),
            F::lit(2.832_976_82),
        ] {
            p = c + p * w;
        }
        p
    };
    let mut x = p * y;
    // Newton on erfc(x) = t: x ← x + (erfc(x) − t) / (2/√π · e^(−x²)).
    let slope_scale = F::lit(core::f64::consts::FRAC_2_SQRT_PI);
    for _ in 0..2 {
        let slope = slope_scale * (-x * x).exp();
        if !(slope > F::zero()) {
            break;
        }
        x += (x.erfc() - t) / slope;
    }
    x
}

/// Giles' single-precision approximation (two polynomial branches in w = −ln(1 − y²)).
fn giles(y: f64) -> f64 {
    let w = -libm::log((1.0 - y) * (1.0 + y));
    let p = if w < 5.0 {
        let w = w - 2.5;
        let mut p = 2.810_226_36e-08;
        p = 3.432_739_39e-07 + p * w;
        p = -3.523_387_7e-06 + p * w;
        p = -4.391_506_54e-06 + p * w;
        p = 0.000_218_580_87 + p * w;
        p = -0.001_253_725_03 + p * w;
        p = -0.004_177_681_64 + p * w;
        p = 0.246_640_727 + p * w;
        1.501_409_41 + p * w
    } else {
        let w = libm::sqrt(w) - 3.0;
        let mut p = -0.000_200_214_257;
        p = 0.000_100_950_558 + p * w;
        p = 0.001_349_343_22 + p * w;
        p = -0.003_673_428_44 + p * w;
        p = 0.005_739_507_73 + p * w;
        p = -0.007_622_461_3 + p * w;
        p = 0.009_438_870_47 + p * w;
        p = 1.001_674_06 + p * w;
        2.832_976_82 + p * w
    };
    p * y
}

#[cfg(test)]
#[allow(
    clippy::float_cmp,
    clippy::cast_possible_truncation,
    reason = "erf⁻¹(0) = 0 and the poles are exact; the f32 side rounds ε to f32 on purpose"
)]
mod tests {
    use super::*;

    /// erfinv(erf(x)) = x to ≤ 1e-7 relative error over the range the planner uses:
    /// ε from 1e-9 to 1 − 1e-9, i.e. |y| ≤ 1 − 2e-9, |x| ≤ 4.2. (Beyond that, rounding y to
    /// f64 alone moves x by more than 1e-7: erf is too flat there for any inverse.)
    #[test]
    fn erfinv_inverts_erf_to_1e_7_relative() {
        let mut worst: f64 = 0.0;
        for k in 1..20_000 {
            let x = -4.2 + 8.4 * (k as f64) / 20_000.0;
            if x == 0.0 {
                continue;
            }
            let back = erfinv(libm::erf(x));
            worst = worst.max(((back - x) / x).abs());
        }
        assert!(worst <= 1e-7, "worst relative error {worst:e}");
        // The ε extremes themselves.
        for eps in [1e-9, 1e-6, 0.01, 0.1, 0.49] {
            let y = 1.0 - 2.0 * eps;
            let x = erfinv(y);
            let slope = 2.0 / core::f64::consts::PI.sqrt() * libm::exp(-x * x);
            let dx = (libm::erf(x) - y) / slope;
            assert!(
                (dx / x).abs() <= 1e-7,
                "eps {eps}: relative error {:e}",
                dx / x
            );
        }
    }

    /// The tail form in f64 agrees with erfinv; in f32 it is accurate to f32 rounding over
    /// every ε the planner accepts, including ε₁ far below f32's 1 − 2ε resolution.
    #[test]
    fn erfinv_tail_matches_in_f64_and_is_accurate_in_f32() {
        let mut worst32: f64 = 0.0;
        for k in 0..4000 {
            // ε from 1e-9 to 0.4999, log-spaced.
            let eps = 10f64.powf(-9.0 + 8.7 * k as f64 / 4000.0).min(0.4999);
            let want = erfinv(1.0 - 2.0 * eps);
            let got64 = erfinv_tail(2.0 * eps);
            // 1e-8: at ε = 1e-9 rounding 1 − 2ε to f64 alone moves erfinv by 1.4e-9 relative
            // (the tail form does not form 1 − 2ε and is the more accurate of the two there).
            assert!(
                ((got64 - want) / want).abs() < 1e-8,
                "eps {eps}: {got64} vs {want}"
            );
            // The f32 planner's ε is itself rounded to f32: compare with erf⁻¹ of that ε.
            let eps32 = eps as f32;
            let want32 = erfinv_tail(2.0 * eps32 as f64);
            let got32 = erfinv_tail(2.0 * eps32) as f64;
            worst32 = worst32.max(((got32 - want32) / want32).abs());
            // Communication side: erf⁻¹(2ε₂ − 1) with ε₂ = 1 − ε, through the tail form of
            // 1 − ε₂ (exact in f64, Sterbenz): erfc of the result gives it back, to 1e-10
            // relative at every ε (3e-12 seen at ε = 1e-9), which is ≤ 1e-10/(2x²) relative
            // in x, the margin factor.
            let e2 = 1.0 - eps;
            let t = 2.0 * (1.0 - e2);
            let got = erfinv_tail(t);
            assert!(
                ((libm::erfc(got) - t) / t).abs() < 1e-10,
                "eps {eps}: erfc({got}) vs {t}: {:e}",
                ((libm::erfc(got) - t) / t).abs()
            );
        }
        assert!(worst32 <= 3e-7, "f32 worst relative error {worst32:e}");
    }

    #[test]
    fn erfinv_known_values() {
        // erf⁻¹(0.5) = 0.476936276204469873381418353643130559808969749059470644703882695919383448...
        assert!((erfinv(0.5) - 0.476_936_276_204_469_9).abs() < 1e-15);
        // erf⁻¹(0.9) = 1.1630871536766740867262542605629475934779325500020816...
        assert!((erfinv(0.9) - 1.163_087_153_676_674).abs() < 1e-14);
        assert_eq!(erfinv(0.0), 0.0);
        assert!((erfinv(-0.9) + erfinv(0.9)).abs() < 1e-15);
        assert!(erfinv(1.5).is_nan());
        assert!(erfinv(f64::NAN).is_nan());
        assert_eq!(erfinv(1.0), f64::INFINITY);
    }
}
