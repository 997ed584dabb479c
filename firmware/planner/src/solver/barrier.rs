//! The log barrier: φ_μ = f + μ·B with B = −Σ ln g_k − Σ ln(u − lo) − Σ ln(hi − u), its value
//! at a point, and the rule that lowers μ along the central path.

use crate::capacity::MAX_VARS_PHASE1 as NP;
use crate::problem::Problem;
use crate::Real;

use super::iterate::Bounds;
use super::kkt::Residuals;
use super::phase::{Phase, PHASE1_PROX};

/// κ_ε: μ is lowered once the μ-subproblem's residual is ≤ κ_ε·μ (IPOPT).
const KAPPA_EPS: f64 = 10.0;
/// κ_μ: μ ← max(μ_end, min(κ_μ·μ, μ^1.5)) (IPOPT's superlinear rule).
const KAPPA_MU: f64 = 0.2;

/// The barrier parameter μ and its end value μ_end = tolerance / 10.
pub(super) struct Barrier<F> {
    mu: F,
    end: F,
}

impl<F: Real> Barrier<F> {
    /// μ = max(μ₀, μ_end).
    pub fn new(mu0: F, tol: F) -> Self {
        let end = tol * F::lit(0.1);
        Self {
            mu: mu0.fmax(end),
            end,
        }
    }

    /// The current μ.
    #[inline(always)]
    pub fn mu(&self) -> F {
        self.mu
    }

    /// Lowers μ ← max(μ_end, min(0.2·μ, μ^1.5)) as often as the μ-subproblem is solved to
    /// within 10·μ at this iterate (several times in one iteration at no evaluation cost).
    pub fn update(&mut self, res: &Residuals<F>) {
        while self.mu > self.end && res.at(self.mu) <= F::lit(KAPPA_EPS) * self.mu {
            self.lower();
        }
    }

    /// One step of the rule, μ ← max(μ_end, min(0.2·μ, μ^1.5)), whatever the residual (the
    /// stagnation rule of [`Settings::fast_warm`](super::Settings::fast_warm)); `false` if μ
    /// is already μ_end.
    pub fn lower(&mut self) -> bool {
        if !(self.mu > self.end) {
            return false;
        }
        self.mu = self
            .end
            .fmax((F::lit(KAPPA_MU) * self.mu).fmin(self.mu * self.mu.root()));
        true
    }
}

/// φ_μ at a point, with the f and B it is made of, so that φ at another μ needs no new
/// evaluation.
#[derive(Clone, Copy)]
pub(super) struct Merit<F> {
    /// φ_μ = f + μ·B.
    pub phi: F,
    /// The phase's objective.
    pub f: F,
    /// The barrier sum B.
    pub barrier: F,
    /// The μ of `phi`.
    pub mu: F,
    /// Phase 2: the smallest of the constraints the pass visited (its kept ones; +∞ without
    /// any). Phase 1: +∞ (not tracked).
    pub min_g: F,
}

impl<F: Real> Merit<F> {
    /// φ at the same point for `mu`: f + μ·B, not evaluated again. `false` if it is not
    /// finite.
    pub fn rebase(&mut self, mu: F) -> bool {
        if self.mu != mu {
            self.phi = self.f + mu * self.barrier;
            if !self.phi.finite() {
                return false;
            }
            self.mu = mu;
        }
        true
    }
}

/// φ_μ, f and B at `z` (phase 1: f = s + ρ/2‖u − u₀‖², around `z_ref`); `None` unless `z` is
/// strictly feasible and φ_μ finite.
pub(super) fn merit<F: Real>(
    p: &Problem<F>,
    phase: Phase,
    z: &[F; NP],
    z_ref: &[F; NP],
    bounds: &Bounds<F>,
    mu: F,
) -> Option<Merit<F>> {
    let n = p.n_vars();
    let s = phase.slack(z, n);
    let mut barrier = NegLnSum::new();
    let mut ok = true;
    let mut min_g = F::lit(f64::INFINITY);
    let track = phase == Phase::Optimality;
    p.for_each_constraint_value(&z[..n], bounds.kept(phase), &mut |_, _, g| {
        // A plain compare: the merit (and so `min_g`) exists only when every g is > 0.
        if track && g < min_g {
            min_g = g;
        }
        let g = g + s;
        if g > F::zero() {
            barrier.add(g);
        } else {
            ok = false;
        }
    });
    for k in 0..n {
        if bounds.is_free(k) {
            let (a, b) = (z[k] - bounds.lo[k], bounds.hi[k] - z[k]);
            if a > F::zero() && b > F::zero() {
                barrier.add_pair(a, b);
            } else {
                ok = false;
            }
        }
    }
    // A point that is not strictly feasible has no φ_μ: its objective is not evaluated.
    if !ok {
        return None;
    }
    let f = match phase {
        Phase::Feasibility => {
            let mut q = F::zero();
            for k in 0..n {
                let d = z[k] - z_ref[k];
                q += d * d;
            }
            s + F::lit(0.5 * PHASE1_PROX) * q
        }
        Phase::Optimality => p.objective(&z[..n]),
    };
    let barrier = barrier.value();
    let phi = f + mu * barrier;
    phi.finite().then_some(Merit {
        phi,
        f,
        barrier,
        mu,
        min_g,
    })
}

/// The barrier sum −Σ ln x over positive x. For f64, term by term. For f32
/// ([`Real::LN_OF_PRODUCT`]) as −ln Π x: the product is kept as mantissa × 2^exponent and
/// takes one logarithm at the end (libm's `logf` was a large share of an MCU tick's
/// instructions, see docs/PERFORMANCE.md;
/// the product is at least as accurate as the f32 sum of the terms' logarithms). A factor
/// outside [2⁻⁶⁰, 2⁶⁰] takes its own logarithm, so that the product cannot leave f32's range.
pub(super) struct NegLnSum<F> {
    sum: F,
    prod: F,
    exp2: i32,
}

/// 2⁻⁶⁰ and 2⁶⁰: the range of the product in [`NegLnSum`].
const TWO_M60: f64 = 8.673_617_379_884_035e-19;
const TWO_P60: f64 = 1.152_921_504_606_847e18;

impl<F: Real> NegLnSum<F> {
    #[inline(always)]
    pub fn new() -> Self {
        Self {
            sum: F::zero(),
            prod: F::one(),
            exp2: 0,
        }
    }

    #[inline(always)]
    pub fn add(&mut self, x: F) {
        if F::LN_OF_PRODUCT && x >= F::lit(TWO_M60) && x <= F::lit(TWO_P60) {
            self.prod *= x;
            if !(self.prod >= F::lit(TWO_M60) && self.prod <= F::lit(TWO_P60)) {
                let (m, e) = self.prod.frexp();
                self.prod = m;
                self.exp2 += e;
            }
        } else {
            self.sum -= x.ln();
        }
    }

    /// −ln a − ln b (in f64 as −(ln a + ln b), as the barrier always added them).
    #[inline(always)]
    pub fn add_pair(&mut self, a: F, b: F) {
        if F::LN_OF_PRODUCT {
            self.add(a);
            self.add(b);
        } else {
            self.sum -= a.ln() + b.ln();
        }
    }

    #[inline(always)]
    pub fn value(&self) -> F {
        if F::LN_OF_PRODUCT {
            let e = F::from_count(self.exp2.unsigned_abs() as usize);
            let e = if self.exp2 < 0 { -e } else { e };
            self.sum - (self.prod.ln() + e * F::lit(core::f64::consts::LN_2))
        } else {
            self.sum
        }
    }
}

#[cfg(test)]
#[allow(
    clippy::float_cmp,
    reason = "the f64 accumulator must equal the term-by-term sum bit for bit"
)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The f32 barrier sum as ln of a product agrees with the f64 sum of logarithms to f32
    /// rounding, over factors from 10⁻³⁰ to 10³⁰ (beyond the product's renormalised range).
    #[test]
    fn f32_barrier_sum_as_log_of_product_matches_the_f64_sum() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for len in [1usize, 2, 10, 100, 2000] {
            for _ in 0..200 {
                let mut buf = [0f32; 2000];
                for x in buf.iter_mut() {
                    *x = libm::powf(10.0, rng.random_range(-30.0..30.0));
                }
                let xs = &buf[..len];
                let mut acc32 = NegLnSum::<f32>::new();
                let mut acc64 = NegLnSum::<f64>::new();
                let mut want = 0.0f64;
                for &x in xs {
                    acc32.add(x);
                    acc64.add(f64::from(x));
                    want -= f64::from(x).ln();
                }
                assert_eq!(acc64.value(), want, "f64 sums term by term");
                let got = f64::from(acc32.value());
                let scale = xs.iter().map(|&x| f64::from(x).ln().abs()).sum::<f64>();
                assert!(
                    (got - want).abs() <= 1e-6 * scale.max(1.0),
                    "len {len}: {got} vs {want}"
                );
            }
        }
    }
}
