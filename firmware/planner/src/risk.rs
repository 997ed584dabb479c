//! The chance constraints of Sec. III, linearised into deterministic constraints (eqs. 11, 13),
//! and the probability bound each one guarantees (Lemma 1, eq. 8).
//!
//! # The zone term
//! For a robot's next position `y` and a zone centre `x_Z ~ N(μ, Σ)`, let `v = μ − y`,
//! `D = ‖v‖` and `a = v/D`. Then `aᵀ(μ − y) = D` and `aᵀΣa = vᵀΣv / vᵀv`, so the common part
//! of eqs. 11 and 13 is
//!
//! ```text
//! m(y) = D − c·σ(v),   σ(v) = √(vᵀΣv / vᵀv),   c = √2·erf⁻¹(1 − 2ε₁)  (sensing, eq. 11)
//!                                               c = √2·erf⁻¹(2ε₂ − 1)  (communication, eq. 13)
//! ```
//!
//! and the constraints are
//!
//! ```text
//! g_l(y_i)      = m_l(y_i) − r_l ≥ 0                              (eq. 11, 14c)
//! h_kj(y_i,y_j) = m_k(y_i) − δ₂·‖y_i − y_j‖ ≥ 0  for every neighbour j of i   (eq. 13, 14d)
//! ```
//!
//! One constraint per neighbour is equivalent to `m_k(y_i) − δ₂·c*_i ≥ 0` with
//! `c*_i = max_j ‖y_i − y_j‖` (eq. 6), and each is smooth. A robot with no neighbour has no
//! link to jam, so it has no communication constraint.
//!
//! To stay finite when `y = μ` exactly, `vᵀv` is replaced by `N = vᵀv + γ` and `vᵀΣv` by
//! `Q = vᵀΣv + γ·tr(Σ)/2` with `γ = 1e-12 m²`; this moves `m` by less than 1e-12 m anywhere
//! a robot can be 1e-6 m from a centre.
//!
//! # Derivatives (with respect to v; with respect to y the gradient flips sign and the
//! Hessian does not)
//!
//! ```text
//! ∇D  = v/D,                       ∇²D  = (I − vvᵀ/D²)/D
//! ψ = Q/N,  ∇ψ = 2(Σv − ψv)/N,     ∇²ψ  = [2Σ − 2ψI − 2∇ψ vᵀ − 2v ∇ψᵀ]/N
//! σ = √ψ,   ∇σ = ∇ψ/(2σ),          ∇²σ  = ∇²ψ/(2σ) − ∇ψ∇ψᵀ/(4σ³)
//! ```
//!
//! # The guarantee (Lemma 1, eq. 8)
//! The tangent half-plane contains the disc, so with `w = x_Z − y ~ N(v, Σ)`
//!
//! ```text
//! P(‖w‖ ≤ b) ≤ P(aᵀw ≤ b) = ½ + ½·erf((b − D)/(√2·σ)),
//! ```
//!
//! with `b = r` for a sensing zone and `b = δ₂·c*` for a communication zone;
//! `m − b ≥ 0` is exactly this bound being ≤ ε₁ (resp. ≤ 1 − ε₂).

use heapless::Vec;
use nalgebra::{Matrix2, Vector2};

use crate::capacity::{MAX_COMM_ZONES, MAX_SENSING_ZONES};
use crate::erfinv::erfinv_tail;
use crate::model::{CommZone, Config, SensingZone, Standoff};
use crate::Real;

/// γ (m²), the guard that keeps the zone term finite at its centre.
pub const CENTRE_GUARD: f64 = 1e-12;

/// Intermediate values of the zone term at one point (see the module docs).
struct TermParts<F> {
    v: Vector2<F>,
    n: F,
    d: F,
    psi: F,
    sigma: F,
    grad_d: Vector2<F>,
    grad_psi: Vector2<F>,
    grad_sigma: Vector2<F>,
}

/// A Config's zones as the constraints see them. Building it is the per-Config work of the
/// constraints (each zone's margin factor c, an erf⁻¹, eq. 9): the planner does it when a
/// Config is applied, not every tick.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ZoneSet<F> {
    /// Eq. 11's zones, in the Config's order.
    pub sensing: Vec<RiskZone<F>, MAX_SENSING_ZONES>,
    /// Eq. 13's zones, in the Config's order.
    pub comm: Vec<RiskZone<F>, MAX_COMM_ZONES>,
    /// The standoff's zone without its centre ([`RiskZone::standoff`]): each tick places a
    /// copy on every target's predicted estimate ([`RiskZone::centred`]).
    pub standoff: Option<RiskZone<F>>,
}

impl<F: Real> ZoneSet<F> {
    /// The zones of `config`.
    pub fn of(config: &Config<F>) -> Self {
        let mut z = Self {
            sensing: Vec::new(),
            comm: Vec::new(),
            standoff: None,
        };
        z.set(config);
        z
    }

    /// Replaces the zones by `config`'s, in place (the capacities are the Config's).
    pub fn set(&mut self, config: &Config<F>) {
        self.sensing.clear();
        self.comm.clear();
        for z in config.sensing_zones.iter() {
            let _ = self.sensing.push(RiskZone::sensing(z));
        }
        for z in config.comm_zones.iter() {
            let _ = self.comm.push(RiskZone::comm(z));
        }
        self.standoff = config.limits.standoff.as_ref().map(RiskZone::standoff);
    }
}

/// A danger zone as the constraints see it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RiskZone<F> {
    /// Mean position of the zone's centre (m).
    pub mean: Vector2<F>,
    /// Covariance of the zone's centre (m²), symmetrised.
    pub cov: Matrix2<F>,
    /// c = √2·erf⁻¹(·), the margin factor of Lemma 2 (eq. 9).
    pub c: F,
    /// r (m) of a sensing zone; 0 for a communication zone.
    pub radius: F,
    /// δ₂ of a communication zone; 0 for a sensing zone.
    pub delta: F,
    /// The braking-aware standoff's stopping term (`crate::problem`, "The braking-aware
    /// standoff"): its closing speed is `s(y) = closing·y + closing_at` in units of √(2·a_max)
    /// (so the stopping distance is `s̃²` metres), smoothed with `closing_core` (m); all zero
    /// for every other zone, which then has no stopping term ([`Self::stopping`]).
    pub closing: Vector2<F>,
    /// See [`Self::closing`] (√m).
    pub closing_at: F,
    /// e of the smoothed positive part `s̃ = (s + √(s² + e))/2` (m); 0: no stopping term.
    pub closing_core: F,
}

impl<F: Real> RiskZone<F> {
    /// Eq. 11's zone: `c = √2·erf⁻¹(1 − 2ε₁)`.
    pub fn sensing(z: &SensingZone<F>) -> Self {
        let k = erfinv_tail(F::lit(2.0) * z.eps);
        Self {
            mean: z.mean,
            cov: z.cov.symmetric_part(),
            c: F::lit(core::f64::consts::SQRT_2) * k,
            radius: z.radius,
            delta: F::zero(),
            ..Self::plain()
        }
    }

    /// Eq. 13's zone: `c = √2·erf⁻¹(2ε₂ − 1)`.
    pub fn comm(z: &CommZone<F>) -> Self {
        let k = erfinv_tail(F::lit(2.0) * (F::one() - z.eps));
        Self {
            mean: z.mean,
            cov: z.cov.symmetric_part(),
            c: F::lit(core::f64::consts::SQRT_2) * k,
            radius: F::zero(),
            delta: z.delta,
            ..Self::plain()
        }
    }

    /// The standoff as a zone (eq. 11's form, with the target as the hostile centre):
    /// `c = √2·erf⁻¹(1 − 2ε_s)`, `r = d_s`; its centre is set per tick by [`Self::centred`].
    pub fn standoff(s: &Standoff<F>) -> Self {
        let k = erfinv_tail(F::lit(2.0) * s.eps);
        Self {
            mean: Vector2::zeros(),
            cov: Matrix2::zeros(),
            c: F::lit(core::f64::consts::SQRT_2) * k,
            radius: s.distance,
            ..Self::plain()
        }
    }

    /// A zone at the origin with every field zero (the constructors' base).
    fn plain() -> Self {
        Self {
            mean: Vector2::zeros(),
            cov: Matrix2::zeros(),
            c: F::zero(),
            radius: F::zero(),
            delta: F::zero(),
            closing: Vector2::zeros(),
            closing_at: F::zero(),
            closing_core: F::zero(),
        }
    }

    /// The stopping term `k(y) = s̃(y)²` of the braking-aware standoff (m) and the scalars of
    /// its derivatives, `∇k = k₁·closing` and `∇²k = k₂·closing·closingᵀ`: with
    /// `s = closing·y + closing_at`, `R = √(s² + e)`, `s̃ = (s + R)/2`, `s̃' = s̃/R` and
    /// `s̃'' = e/(2R³)`,
    ///
    /// ```text
    /// k₁ = 2·s̃·s̃' = 2·s̃²/R,     k₂ = 2·(s̃'² + s̃·s̃'') = 2·s̃²/R² + s̃·e/R³.
    /// ```
    ///
    /// All zero without a stopping term (`closing_core` = 0). Out of line: every term
    /// evaluation shares it.
    #[inline(never)]
    pub fn stopping(&self, y: &Vector2<F>) -> (F, F, F) {
        let e = self.closing_core;
        if !(e > F::zero()) {
            return (F::zero(), F::zero(), F::zero());
        }
        let s = self.closing.dot(y) + self.closing_at;
        let r = (s * s + e).root();
        let t = (s + r) * F::lit(0.5);
        let k1 = F::lit(2.0) * t * t / r;
        (t * t, k1, k1 / r + t * e / (r * r * r))
    }

    /// This zone centred on N(`mean`, `cov`): the standoff on a target's predicted position
    /// estimate.
    #[inline]
    pub fn centred(&self, mean: Vector2<F>, cov: Matrix2<F>) -> Self {
        Self {
            mean,
            cov: cov.symmetric_part(),
            ..*self
        }
    }

    #[inline]
    fn guarded(&self, y: &Vector2<F>) -> (Vector2<F>, F, F) {
        let v = self.mean - y;
        let g = F::lit(CENTRE_GUARD);
        let n = v.norm_squared() + g;
        let q = (v.transpose() * self.cov * v)[0]
            + g * (self.cov[(0, 0)] + self.cov[(1, 1)]) * F::lit(0.5);
        (v, n, q)
    }

    /// D and σ at `y`: the distance to the mean and the standard deviation along it (m).
    #[inline]
    pub fn distance_and_sigma(&self, y: &Vector2<F>) -> (F, F) {
        let (_, n, q) = self.guarded(y);
        (n.root(), (q / n).root())
    }

    /// m(y) = D − c·σ, less the stopping term k(y) of a braking-aware standoff
    /// ([`Self::stopping`]; zero for every other zone).
    /// Out of line: one copy for every caller (flash on the MCU).
    #[inline(never)]
    pub fn term(&self, y: &Vector2<F>) -> F {
        let (d, sigma) = self.distance_and_sigma(y);
        d - self.c * sigma - self.stopping(y).0
    }

    /// The pieces shared by the gradient and the Hessian of m.
    #[inline]
    fn parts(&self, y: &Vector2<F>) -> TermParts<F> {
        let (v, n, q) = self.guarded(y);
        let two = F::lit(2.0);
        let d = n.root();
        let psi = q / n;
        let sigma = psi.root();
        let grad_d = v / d;
        let grad_psi = (self.cov * v - v * psi) * (two / n);
        let grad_sigma = grad_psi / (two * sigma);
        TermParts {
            v,
            n,
            d,
            psi,
            sigma,
            grad_d,
            grad_psi,
            grad_sigma,
        }
    }

    /// m(y) with its gradient with respect to y.
    #[inline]
    pub fn term_gradient(&self, y: &Vector2<F>) -> (F, Vector2<F>) {
        let t = self.parts(y);
        let (k, k1, _) = self.stopping(y);
        // d/dy = −d/dv.
        (
            t.d - self.c * t.sigma - k,
            -(t.grad_d - t.grad_sigma * self.c) - self.closing * k1,
        )
    }

    /// m(y) with its gradient and Hessian with respect to y.
    pub fn term_derivatives(&self, y: &Vector2<F>) -> (F, Vector2<F>, Matrix2<F>) {
        let t = self.parts(y);
        let two = F::lit(2.0);
        let id = Matrix2::identity();
        let hess_d = (id - t.v * t.v.transpose() / t.n) / t.d;
        let hess_psi = (self.cov * two
            - id * (two * t.psi)
            - t.grad_psi * t.v.transpose() * two
            - t.v * t.grad_psi.transpose() * two)
            / t.n;
        let hess_sigma = hess_psi / (two * t.sigma)
            - t.grad_psi * t.grad_psi.transpose() / (F::lit(4.0) * t.sigma * t.psi);
        let (k, k1, k2) = self.stopping(y);
        let value = t.d - self.c * t.sigma - k;
        // d/dy = −d/dv; the Hessian keeps its sign.
        let grad = -(t.grad_d - t.grad_sigma * self.c) - self.closing * k1;
        let hess = hess_d - hess_sigma * self.c - self.closing * self.closing.transpose() * k2;
        (value, grad, hess)
    }

    /// The bound of Lemma 1 (eq. 8) on the probability that the zone's disc of radius `b`
    /// (r, or δ₂·c*) reaches `y`.
    pub fn probability_bound(&self, y: &Vector2<F>, b: F) -> F {
        let (d, sigma) = self.distance_and_sigma(y);
        let half = F::lit(0.5);
        half + half * ((b - d) / (F::lit(core::f64::consts::SQRT_2) * sigma)).erf()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn zone(rng: &mut ChaCha8Rng) -> RiskZone<f64> {
        let a: f64 = rng.random_range(0.01..0.5);
        let b: f64 = rng.random_range(0.01..0.5);
        let c: f64 = rng.random_range(-0.9..0.9) * (a * b).sqrt();
        RiskZone::sensing(&SensingZone {
            mean: Vector2::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)),
            cov: Matrix2::new(a, c, c, b),
            radius: 0.5,
            eps: rng.random_range(0.01..0.49),
        })
    }

    /// `term_derivatives` against `term` and `term_gradient`, and its gradient and Hessian
    /// against central differences, at `y`.
    fn assert_term_derivatives_match(z: &RiskZone<f64>, y: &Vector2<f64>) {
        let (v, g, hs) = z.term_derivatives(y);
        assert!((v - z.term(y)).abs() < 1e-12);
        assert_eq!(z.term_gradient(y), (v, g));
        let h = 1e-6;
        for k in 0..2 {
            let mut yp = *y;
            let mut ym = *y;
            yp[k] += h;
            ym[k] -= h;
            let fd = (z.term(&yp) - z.term(&ym)) / (2.0 * h);
            assert!((fd - g[k]).abs() <= 1e-6 * g.amax().max(1.0), "grad {k}");
            let fdg = (z.term_derivatives(&yp).1 - z.term_derivatives(&ym).1) / (2.0 * h);
            for l in 0..2 {
                assert!(
                    (fdg[l] - hs[(l, k)]).abs() <= 1e-5 * hs.amax().max(1.0),
                    "hess {l}{k}"
                );
            }
        }
    }

    #[test]
    fn term_derivatives_match_central_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..2000 {
            let z = zone(&mut rng);
            let y = Vector2::new(rng.random_range(-4.0..4.0), rng.random_range(-4.0..4.0));
            if (y - z.mean).norm() < 0.05 {
                continue;
            }
            assert_term_derivatives_match(&z, &y);
        }
    }

    /// The braking-aware standoff's term, stopping term included (`Self::stopping`), against
    /// central differences, on both sides of the closing speed's smoothed kink.
    #[test]
    fn braked_term_derivatives_match_central_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for _ in 0..2000 {
            let mut z = zone(&mut rng);
            let a: f64 = rng.random_range(-1.0..1.0);
            z.closing = Vector2::new(a.cos(), a.sin()) * rng.random_range(0.5..8.0);
            z.closing_at = rng.random_range(-10.0..10.0);
            z.closing_core = rng.random_range(0.001..0.05);
            let y = Vector2::new(rng.random_range(-4.0..4.0), rng.random_range(-4.0..4.0));
            if (y - z.mean).norm() < 0.05 {
                continue;
            }
            assert_term_derivatives_match(&z, &y);
        }
    }

    #[test]
    fn margin_factor_follows_lemma_2() {
        // ε₁ = 0.5 − erf(1/√2)/2 ≈ 0.1587 gives κ√2 = 1 (one standard deviation).
        let eps = 0.5 - 0.5 * libm::erf(core::f64::consts::FRAC_1_SQRT_2);
        let z = RiskZone::sensing(&SensingZone {
            mean: Vector2::zeros(),
            cov: Matrix2::identity(),
            radius: 1.0,
            eps,
        });
        assert!((z.c - 1.0).abs() < 1e-12);
        // On the constraint boundary the bound of eq. 8 equals ε.
        let y = Vector2::new(2.0, 0.0); // D = 2 = r + c·σ
        assert!((z.term(&y) - z.radius).abs() < 1e-12);
        assert!((z.probability_bound(&y, z.radius) - eps).abs() < 1e-12);
    }

    #[test]
    fn term_is_finite_at_the_centre() {
        let z = RiskZone::<f64>::comm(&CommZone {
            mean: Vector2::new(1.0, 2.0),
            cov: Matrix2::new(0.2, 0.05, 0.05, 0.1),
            delta: 1.0,
            eps: 0.9,
        });
        let (v, g, h) = z.term_derivatives(&Vector2::new(1.0, 2.0));
        assert!(
            v.is_finite() && g.iter().all(|x| x.is_finite()) && h.iter().all(|x| x.is_finite())
        );
        assert!(v < 0.0);
    }
}
