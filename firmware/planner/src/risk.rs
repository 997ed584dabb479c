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
//!
//! # The posterior (issue #13: `belief = "posterior"`)
//! A zone whose belief has moved from the prior ([`crate::belief`]) carries it as
//! [`RiskZone::posterior`]. Its term is then a smooth minimum of the prior's m₁ and the
//! posterior's m₂ (each as above, with the same c),
//!
//! ```text
//! m = (m₁ + m₂ − R)/2,   R = √((m₁ − m₂)² + κ²),   κ = SOFT_MIN_WIDTH,
//! ```
//!
//! and since R ≥ |m₁ − m₂|, m ≤ min(m₁, m₂): a constraint `m − b ≥ 0` implies both the prior's
//! and the posterior's, so eq. 8's bound under the Config's prior still holds at every
//! feasible point; the posterior only adds caution (where m₂ < m₁, near the attacks), and
//! costs at most κ/2 where the two cross. With `Δ = m₁ − m₂`, `p₁ = (1 − Δ/R)/2`,
//! `p₂ = (1 + Δ/R)/2`:
//!
//! ```text
//! ∇m = p₁∇m₁ + p₂∇m₂,   ∇²m = p₁∇²m₁ + p₂∇²m₂ − κ²/(2R³)·(∇m₁ − ∇m₂)(∇m₁ − ∇m₂)ᵀ.
//! ```
//!
//! The reported probability bound is the larger of the two Gaussians' (each bounds its own).

use heapless::Vec;
use nalgebra::{Matrix2, Vector2};

#[cfg(feature = "belief")]
use crate::belief::{Gaussian, ZoneBelief};
use crate::capacity::{MAX_COMM_ZONES, MAX_SENSING_ZONES};
use crate::erfinv::erfinv_tail;
use crate::model::{CommZone, Config, SensingZone, Standoff};
use crate::Real;

/// γ (m²), the guard that keeps the zone term finite at its centre.
pub const CENTRE_GUARD: f64 = 1e-12;

/// κ (m) of the smooth minimum of the prior's and the posterior's terms (module docs, "The
/// posterior"): it costs at most κ/2 of margin.
pub const SOFT_MIN_WIDTH: f64 = 0.05;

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
        let mut z = Self::empty();
        z.set(config);
        z
    }

    /// No zones (until [`Self::set`]).
    pub const fn empty() -> Self {
        Self {
            sensing: Vec::new(),
            comm: Vec::new(),
            standoff: None,
        }
    }

    /// Replaces the zones by `config`'s, in place (the capacities are the Config's).
    pub fn set(&mut self, config: &Config<F>) {
        self.sensing.clear();
        self.comm.clear();
        for z in config.sensing_zones.iter() {
            push_zone(&mut self.sensing, &RiskZone::sensing(z));
        }
        for z in config.comm_zones.iter() {
            push_zone(&mut self.comm, &RiskZone::comm(z));
        }
        self.standoff = config.limits.standoff.as_ref().map(RiskZone::standoff);
    }

    /// Gives each zone whose belief has moved from its prior that belief as its posterior
    /// (module docs, "The posterior"); a zone still at its prior has none.
    #[cfg(feature = "belief")]
    pub fn inform(&mut self, belief: &ZoneBelief<F>) {
        let pairs = self
            .sensing
            .iter_mut()
            .zip(belief.sensing.iter())
            .chain(self.comm.iter_mut().zip(belief.comm.iter()));
        for (z, g) in pairs {
            z.posterior = (g.mean != z.mean || g.cov != z.cov).then_some(*g);
        }
    }
}

/// Appends `zone` to `zones`. Out of line: one copy for both kinds of zone (flash).
#[inline(never)]
fn push_zone<F: Real, const N: usize>(zones: &mut Vec<RiskZone<F>, N>, zone: &RiskZone<F>) {
    let _ = zones.push(*zone);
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
    /// The attack-informed belief of the centre, when it has moved from the prior
    /// (module docs, "The posterior"); `None`: the prior alone (the paper). Only with the
    /// `belief` feature: without it a zone is its prior, and 28 bytes smaller in f32 (every
    /// copy of a zone in the tick and the solve is shorter: flash on the MCU).
    #[cfg(feature = "belief")]
    pub posterior: Option<Gaussian<F>>,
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

    /// The same zone in another precision (each number rounded to nearest).
    pub fn cast<G: Real>(&self) -> RiskZone<G> {
        let c = |x: F| G::lit(x.to_f64());
        RiskZone {
            mean: self.mean.map(c),
            cov: self.cov.map(c),
            c: c(self.c),
            radius: c(self.radius),
            delta: c(self.delta),
            closing: self.closing.map(c),
            closing_at: c(self.closing_at),
            closing_core: c(self.closing_core),
            #[cfg(feature = "belief")]
            posterior: self.posterior.map(|g| Gaussian {
                mean: g.mean.map(c),
                cov: g.cov.map(c),
            }),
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
            #[cfg(feature = "belief")]
            posterior: None,
        }
    }

    /// This zone with the prior replaced by `g` and no posterior: the posterior's own term.
    #[inline]
    #[cfg(feature = "belief")]
    fn under(&self, g: &Gaussian<F>) -> Self {
        Self {
            mean: g.mean,
            cov: g.cov,
            posterior: None,
            ..*self
        }
    }

    /// The smooth minimum of two terms with their gradients and Hessians (module docs, "The
    /// posterior"); the prior's first. Out of line (flash).
    #[inline(never)]
    #[cfg(feature = "belief")]
    fn soft_min(
        (m1, g1, h1): (F, Vector2<F>, Matrix2<F>),
        (m2, g2, h2): (F, Vector2<F>, Matrix2<F>),
    ) -> (F, Vector2<F>, Matrix2<F>) {
        let k = F::lit(SOFT_MIN_WIDTH);
        let half = F::lit(0.5);
        let delta = m1 - m2;
        let r = (delta * delta + k * k).root();
        let (p1, p2) = (half * (F::one() - delta / r), half * (F::one() + delta / r));
        let dg = g1 - g2;
        (
            half * (m1 + m2 - r),
            g1 * p1 + g2 * p2,
            h1 * p1 + h2 * p2 - dg * dg.transpose() * (half * k * k / (r * r * r)),
        )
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
    /// With a posterior, the smooth minimum of the prior's and its (module docs); the
    /// posterior's term is this function's, called again on the zone under the posterior (which
    /// has none), so its code is not inlined twice.
    #[inline(never)]
    pub fn term(&self, y: &Vector2<F>) -> F {
        let m = self.prior_term(y);
        #[cfg(feature = "belief")]
        if let Some(g) = &self.posterior {
            let z = (Vector2::zeros(), Matrix2::zeros());
            return Self::soft_min((m, z.0, z.1), (self.under(g).term(y), z.0, z.1)).0;
        }
        m
    }

    /// m(y) of the prior alone.
    #[inline]
    fn prior_term(&self, y: &Vector2<F>) -> F {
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
        #[cfg(feature = "belief")]
        if let Some(g) = &self.posterior {
            return self.posterior_gradient(g, y);
        }
        self.prior_gradient(y)
    }

    /// [`Self::term_gradient`] with a posterior `g`. Out of line: one copy for every caller
    /// (flash on the MCU), and the paper's formulation never calls it.
    #[inline(never)]
    #[cfg(feature = "belief")]
    fn posterior_gradient(&self, g: &Gaussian<F>, y: &Vector2<F>) -> (F, Vector2<F>) {
        let (a, b) = (self.prior_gradient(y), self.under(g).prior_gradient(y));
        let h = Matrix2::zeros();
        let (m, grad, _) = Self::soft_min((a.0, a.1, h), (b.0, b.1, h));
        (m, grad)
    }

    /// m(y) of the prior alone with its gradient. Out of line: one copy for the prior's path
    /// and [`Self::posterior_gradient`]'s two calls (flash on the MCU).
    #[inline(never)]
    fn prior_gradient(&self, y: &Vector2<F>) -> (F, Vector2<F>) {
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
        #[cfg(feature = "belief")]
        if let Some(g) = &self.posterior {
            return self.posterior_derivatives(g, y);
        }
        self.prior_derivatives(y)
    }

    /// [`Self::term_derivatives`] with a posterior `g`. Out of line, as
    /// [`Self::posterior_gradient`].
    #[inline(never)]
    #[cfg(feature = "belief")]
    fn posterior_derivatives(
        &self,
        g: &Gaussian<F>,
        y: &Vector2<F>,
    ) -> (F, Vector2<F>, Matrix2<F>) {
        Self::soft_min(
            self.prior_derivatives(y),
            self.under(g).prior_derivatives(y),
        )
    }

    /// m(y) of the prior alone with its gradient and Hessian.
    fn prior_derivatives(&self, y: &Vector2<F>) -> (F, Vector2<F>, Matrix2<F>) {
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
    /// (r, or δ₂·c*) reaches `y`; with a posterior, the larger of the prior's and its.
    pub fn probability_bound(&self, y: &Vector2<F>, b: F) -> F {
        let (d, sigma) = self.distance_and_sigma(y);
        let half = F::lit(0.5);
        let p = half + half * ((b - d) / (F::lit(core::f64::consts::SQRT_2) * sigma)).erf();
        #[cfg(feature = "belief")]
        if let Some(g) = &self.posterior {
            return p.fmax_outlined(self.under(g).probability_bound(y, b));
        }
        p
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

    /// A zone with a posterior: the smooth minimum's gradient and Hessian (module docs, "The
    /// posterior") against central differences, where either term binds and where they cross.
    #[test]
    fn posterior_term_derivatives_match_central_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for _ in 0..2000 {
            let mut z = zone(&mut rng);
            let q = zone(&mut rng);
            z.posterior = Some(Gaussian {
                mean: q.mean,
                cov: q.cov,
            });
            let y = Vector2::new(rng.random_range(-4.0..4.0), rng.random_range(-4.0..4.0));
            if (y - z.mean).norm() < 0.05 || (y - q.mean).norm() < 0.05 {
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
