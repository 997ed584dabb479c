//! The attack-informed zone belief (issue #13, item 1): each zone's centre, N(μ, Σ) in the
//! Config (the paper's prior, Sec. II), is conditioned on the attacks the robots report and
//! moment-matched back to a Gaussian.
//!
//! # The evidence
//! - **Sensor damage** (eq. 2): the world damages a robot inside a sensing disc and reports it
//!   until one tick after it left, so `sensor_ok` turning false at tick k says "a sensing centre
//!   lies within r of the robot's position x_k". Only the onset (ok → damaged) is used: the
//!   ticks after it repeat the same evidence, and conditioning twice on one event is not Bayes.
//! - **Jamming** (eqs. 3, 5, 6): `link_ok = false` at tick k says the robot was jammed at k − 1:
//!   a jammer lies within δ₂·c* of x_{k−1}, with c* its distance then to its farthest neighbour
//!   within `comm_range`, the world's model. Again only the onset.
//!
//! # Conditioning on a disc, with several zones of a kind
//! Let A_k = {x_k ∈ disc(x, ρ_k)} for zone k (ρ_k = r_k, or δ_k·c*), P_k = P(A_k) under zone
//! k's belief and the zones independent. The evidence is A = ∪ A_k, P(A) = 1 − Π(1 − P_k), and
//! zone k's exact posterior is the mixture
//!
//! ```text
//! p(x_k | A) = [1_{A_k}·N(x_k) + Q_k·1_{¬A_k}·N(x_k)] / P(A),   Q_k = 1 − Π_{j≠k}(1 − P_j),
//! ```
//!
//! (the event is explained by zone k, or zone k is outside its disc and another zone explains
//! it). Its mass, mean and covariance come from the raw moments of N restricted to the disc
//! ([`disc_moments`]) and to its complement (the whole plane's less the disc's); the belief
//! becomes the Gaussian with those moments (moment matching, the KL projection onto Gaussians).
//! With one zone of the kind, Q = 0 and this is plain conditioning on the disc.
//!
//! # The disc's moments: a fixed quadrature in the Gaussian's frame
//! As in the exact-risk integrator (hil-sim/src/risk/exact.rs): whiten, c = μ + L·z with
//! LLᵀ = Σ, z ~ N(0, I), d = y − μ; a ray z = s·u meets the disc for s in [s₋, s₊],
//! `s± = (B ± √D)/A`, `A = uᵀLᵀLu`, `B = u·Lᵀd`, `C = ‖d‖² − ρ²`, `D = B² − AC`. Along a ray
//! the standard normal's radial integrals are closed-form (E(s) = e^(−s²/2)):
//!
//! ```text
//! R₀ = ∫ e^(−s²/2) s ds   = E(s₋) − E(s₊)                                        (mass)
//! R₁ = ∫ e^(−s²/2) s² ds  = s₋E(s₋) − s₊E(s₊) + √(π/2)·(erfc(s₋/√2) − erfc(s₊/√2))  (first)
//! R₂ = ∫ e^(−s²/2) s³ ds  = (s₋² + 2)E(s₋) − (s₊² + 2)E(s₊)                         (second)
//! m₀ = (1/2π)∮ R₀ dθ,  m₁ = (1/2π)∮ R₁ u dθ,  m₂ = (1/2π)∮ R₂ uuᵀ dθ,
//! ```
//!
//! and about μ the disc's raw moments are m₀, L·m₁ and L·m₂·Lᵀ. The angle is integrated with
//! [`NODES`] midpoint nodes:
//! - **μ inside the disc** (C ≤ 0): every ray leaves the disc once (s₋ = 0); the integrand is
//!   smooth and periodic in θ, so the midpoint rule converges geometrically.
//! - **μ outside** (C > 0): the rays that meet the disc fill the sector where
//!   `D = uᵀMu ≥ 0`, `M = (Lᵀd)(Lᵀd)ᵀ − C·LᵀL`, indefinite (det M = −det Σ·ρ²·C < 0). With
//!   M's eigenpairs (λ₊ > 0, e₊) and (λ₋ < 0, e₋), e₊·Lᵀd > 0, the rays are the directions
//!   at an angle |θ| ≤ β from e₊, tan β = √(λ₊/−λ₋). In the half-angle variable τ = tan(θ/2),
//!   `u = ((1 − τ²)·e₊ + 2τ·e₋)/(1 + τ²)`, dθ = 2dτ/(1 + τ²), |τ| ≤ T = tan(β/2) =
//!   1/(ρ + √(ρ² + 1)), ρ = √(−λ₋/λ₊) (T ≤ 1, so the nodes stay spread in θ even as μ nears
//!   the disc's edge and β → π/2). With τ = T·cos t, t ∈ (0, π), D has a simple zero in τ at
//!   the ends, so √D ∝ sin t there; every Rₖ is an odd function of √D (swapping s₊ and s₋
//!   negates it), so the integrand times dτ/dt = T·sin t is smooth and even in t, and the
//!   midpoint rule in t converges geometrically too, however narrow the sector (no trig is
//!   evaluated: the nodes' cosines come by rotation from one constant).
//!
//! Tests: against 10⁶-sample Monte Carlo (here) and against the exact-risk quadrature's
//! probability (hil-sim/tests/belief_quadrature.rs).
//!
//! # Robustness
//! - Evidence in the far tail (P(A) < [`MIN_EVIDENCE_MASS`]: the quadrature's mass is then
//!   mostly rounding) falls back to the Gaussian-product approximation: the disc as a Gaussian
//!   likelihood N(x; y, ρ²/4·I) (the uniform disc's covariance), attributed to the zones by
//!   their marginal likelihoods N(y; μ_k, Σ_k + ρ_k²/4·I), posterior `Σ' = (I − K)Σ`,
//!   `μ' = μ + K(y − μ)`, `K = Σ(Σ + Λ)⁻¹`, always positive definite.
//! - One event shrinks no direction's variance below [`MAX_SHRINK`] of what it was (the
//!   generalised eigenvalues of Σ' against Σ are raised to it), and no variance falls below
//!   [`MIN_VARIANCE`]; a result that is not finite leaves the belief as it was.
//!
//! Planning with the belief without losing the prior's guarantee: [`crate::risk`], "The
//! posterior".

use heapless::Vec;
use nalgebra::{Matrix2, Vector2};

use crate::capacity::{MAX_COMM_ZONES, MAX_SENSING_ZONES};
use crate::model::Config;
use crate::real::norm;
use crate::Real;

/// Angular nodes of the disc quadrature (module docs).
pub const NODES: usize = 32;
/// cos and sin of π/(2·[`NODES`]): the first sector node; every other node by rotation.
const HALF_STEP: (f64, f64) = (0.998_795_456_205_172_4, 0.049_067_674_327_418_01);
/// Below this evidence mass the Gaussian-product fallback is used (module docs).
pub const MIN_EVIDENCE_MASS: f64 = 1e-3;
/// The least fraction of a direction's variance one event keeps (module docs).
pub const MAX_SHRINK: f64 = 0.02;
/// The least variance of a belief in any direction (m²; 1 mm standard deviation).
pub const MIN_VARIANCE: f64 = 1e-6;

/// A zone centre's belief N(mean, cov).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gaussian<F> {
    /// μ (m).
    pub mean: Vector2<F>,
    /// Σ (m²), symmetric positive definite.
    pub cov: Matrix2<F>,
}

/// Raw moments of a Gaussian restricted to a region, about the Gaussian's mean:
/// `mass = P(A)`, `first = E[(x − μ)·1_A]`, `second = E[(x − μ)(x − μ)ᵀ·1_A]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Moments<F> {
    /// P(A).
    pub mass: F,
    /// E[(x − μ)·1_A] (m).
    pub first: Vector2<F>,
    /// E[(x − μ)(x − μ)ᵀ·1_A] (m²).
    pub second: Matrix2<F>,
}

/// The lower Cholesky factor of a 2×2 symmetric matrix; `None` unless positive definite.
fn cholesky<F: Real>(s: &Matrix2<F>) -> Option<Matrix2<F>> {
    let l11 = s[(0, 0)].root();
    let l21 = s[(1, 0)] / l11;
    let l22 = (s[(1, 1)] - l21 * l21).root();
    (l11 > F::zero() && l22 > F::zero() && l21.finite())
        .then(|| Matrix2::new(l11, F::zero(), l21, l22))
}

/// The moments of `g` restricted to the disc of radius `radius` around `centre` (module docs,
/// "The disc's moments"). Zero for a radius ≤ 0; `None` when Σ is not positive definite.
#[inline(never)]
pub fn disc_moments<F: Real>(
    g: &Gaussian<F>,
    centre: &Vector2<F>,
    radius: F,
) -> Option<Moments<F>> {
    let l = cholesky(&g.cov.symmetric_part())?;
    let zero = F::zero();
    let mut m0 = zero;
    let mut m1 = Vector2::zeros();
    let mut m2 = Matrix2::zeros();
    if radius > zero {
        let two = F::lit(2.0);
        let d = centre - g.mean;
        let gram = l.transpose() * l;
        let v = l.transpose() * d;
        let c = d.norm_squared() - radius * radius;
        let full = !(c > zero);
        // The sector's frame (module docs): M's eigenpairs, e₊ towards Lᵀd.
        let m = v * v.transpose() - gram * c;
        let p = (m[(0, 0)] + m[(1, 1)]) / two;
        let h = (m[(0, 0)] - m[(1, 1)]) / two;
        let q = (h * h + m[(0, 1)] * m[(0, 1)]).root();
        let (lp, lm) = (p + q, p - q);
        let mut ep = if h >= zero {
            Vector2::new(lp - m[(1, 1)], m[(0, 1)])
        } else {
            Vector2::new(m[(0, 1)], lp - m[(0, 0)])
        };
        ep /= norm(&ep);
        if ep.dot(&v) < zero {
            ep = -ep;
        }
        let em = Vector2::new(-ep.y, ep.x);
        // T = tan(β/2) with tan β = √(λ₊/−λ₋), as 1/(ρ + √(ρ² + 1)), ρ = √(−λ₋/λ₊): finite
        // as μ nears the disc's edge (λ₋ → 0⁻, β → π/2).
        let rho = (-lm / lp).fmax_outlined(zero).root();
        let t_half = F::one() / (rho + (rho * rho + F::one()).root());
        // Midpoint nodes: (k + ½)·2π/N around the circle, or (k + ½)·π/N in t.
        let (c0, s0) = (F::lit(HALF_STEP.0), F::lit(HALF_STEP.1));
        let (mut cs, mut sn) = if full {
            (c0 * c0 - s0 * s0, two * c0 * s0)
        } else {
            (c0, s0)
        };
        let (dc, ds) = (cs * cs - sn * sn, two * cs * sn);
        let n = F::from_count(NODES);
        let rt_half_pi = F::lit(1.253_314_137_315_500_3);
        let inv_rt2 = F::lit(core::f64::consts::FRAC_1_SQRT_2);
        for _ in 0..NODES {
            let (u, weight) = if full {
                (Vector2::new(cs, sn), F::one() / n)
            } else {
                let tau = t_half * cs;
                let w2 = F::one() + tau * tau;
                (
                    (ep * (F::one() - tau * tau) + em * (two * tau)) / w2,
                    t_half * sn / (n * w2),
                )
            };
            let a = u.dot(&(gram * u));
            let b = u.dot(&v);
            let root = (b * b - a * c).fmax_outlined(zero).root();
            let hi = (b + root) / a;
            let lo = if full { zero } else { (b - root) / a };
            let (e_lo, e_hi) = ((-lo * lo / two).exp(), (-hi * hi / two).exp());
            let r0 = e_lo - e_hi;
            let r1 = lo * e_lo - hi * e_hi
                + rt_half_pi * ((lo * inv_rt2).erfc() - (hi * inv_rt2).erfc());
            let r2 = (lo * lo + two) * e_lo - (hi * hi + two) * e_hi;
            m0 += weight * r0;
            m1 += u * (weight * r1);
            m2 += u * u.transpose() * (weight * r2);
            (cs, sn) = (cs * dc - sn * ds, sn * dc + cs * ds);
        }
    }
    Some(Moments {
        mass: m0,
        first: l * m1,
        second: l * m2 * l.transpose(),
    })
}

/// Raises the generalised eigenvalues of `post` against `prior` to [`MAX_SHRINK`] and its
/// eigenvalues to [`MIN_VARIANCE`], symmetric (module docs, "Robustness").
#[inline(never)]
fn guarded_cov<F: Real>(post: &Matrix2<F>, prior: &Matrix2<F>) -> Matrix2<F> {
    let mut s = post.symmetric_part();
    // det(S − λP) = 0: det P·λ² − (s11·p22 + s22·p11 − 2·s12·p12)·λ + det S = 0.
    let (a, b, c) = (
        prior.determinant(),
        s[(0, 0)] * prior[(1, 1)] + s[(1, 1)] * prior[(0, 0)]
            - F::lit(2.0) * s[(0, 1)] * prior[(0, 1)],
        s.determinant(),
    );
    let lambda = (b
        - (b * b - F::lit(4.0) * a * c)
            .fmax_outlined(F::zero())
            .root())
        / (F::lit(2.0) * a);
    let kappa = F::lit(MAX_SHRINK);
    if !(lambda >= kappa) {
        s += prior * (kappa - lambda.fmin_outlined(kappa).fmax_outlined(F::zero()));
    }
    let half = (s[(0, 0)] + s[(1, 1)]) / F::lit(2.0);
    let h = (s[(0, 0)] - s[(1, 1)]) / F::lit(2.0);
    let lmin = half - (h * h + s[(0, 1)] * s[(0, 1)]).root();
    let floor = F::lit(MIN_VARIANCE);
    if !(lmin >= floor) {
        s += Matrix2::identity() * (floor - lmin.fmin_outlined(floor));
    }
    s
}

/// The 2×2 inverse; `None` when singular or not finite.
fn inverse<F: Real>(m: &Matrix2<F>) -> Option<Matrix2<F>> {
    let det = m.determinant();
    let inv = Matrix2::new(m[(1, 1)], -m[(0, 1)], -m[(1, 0)], m[(0, 0)]) / det;
    inv.iter().all(|x| x.finite()).then_some(inv)
}

/// Conditions the beliefs `zones` (one kind) on "some zone k lies within `radii[k]` of `at`"
/// (module docs). Zones with a radius ≤ 0 cannot explain it and are left alone.
#[inline(never)]
pub fn condition<F: Real>(zones: &mut [Gaussian<F>], radii: &[F], at: &Vector2<F>) {
    let n = zones
        .len()
        .min(radii.len())
        .min(MAX_SENSING_ZONES + MAX_COMM_ZONES);
    let mut moments = [None; MAX_SENSING_ZONES + MAX_COMM_ZONES];
    let mut miss = F::one();
    for k in 0..n {
        moments[k] = disc_moments(&zones[k], at, radii[k]);
        if let Some(m) = moments[k] {
            miss *= F::one() - m.mass.fmax_outlined(F::zero()).fmin_outlined(F::one());
        }
    }
    let evidence = F::one() - miss;
    if evidence >= F::lit(MIN_EVIDENCE_MASS) {
        for k in 0..n {
            let Some(m) = moments[k] else { continue };
            let p = m.mass.fmax_outlined(F::zero()).fmin_outlined(F::one());
            // Q_k = 1 − Π_{j≠k}(1 − P_j), without dividing by 1 − P_k.
            let mut others = F::one();
            for j in (0..n).filter(|&j| j != k) {
                if let Some(o) = moments[j] {
                    others *= F::one() - o.mass.fmax_outlined(F::zero()).fmin_outlined(F::one());
                }
            }
            let q = F::one() - others;
            let g = zones[k];
            // Raw moments about μ of the mixture: the disc's plus Q·(the plane's − the disc's).
            let mass = p + q * (F::one() - p);
            let first = (m.first * (F::one() - q)) / mass;
            let second = (m.second + (g.cov - m.second) * q) / mass;
            let cov = second - first * first.transpose();
            set_guarded(&mut zones[k], g.mean + first, &cov);
        }
    } else {
        product_fallback(&mut zones[..n], radii, at);
    }
}

/// Replaces `g` by N(mean, guarded cov) if everything is finite.
#[inline(never)]
fn set_guarded<F: Real>(g: &mut Gaussian<F>, mean: Vector2<F>, cov: &Matrix2<F>) {
    let cov = guarded_cov(cov, &g.cov);
    if mean.iter().chain(cov.iter()).all(|x| x.finite()) {
        *g = Gaussian { mean, cov };
    }
}

/// The far-tail fallback (module docs, "Robustness"): the disc as a Gaussian likelihood,
/// attributed by marginal likelihood, each zone moved by its share (moment-matched mixture of
/// the product posterior and the belief).
#[inline(never)]
fn product_fallback<F: Real>(zones: &mut [Gaussian<F>], radii: &[F], at: &Vector2<F>) {
    let n = zones.len().min(radii.len());
    // Per zone: (quadratic form, det S, S⁻¹), S = Σ + ρ²/4·I (Σ is symmetric: the belief's
    // covariances always are).
    let mut fit = [None; MAX_SENSING_ZONES + MAX_COMM_ZONES];
    let mut best = None::<F>;
    for k in 0..n {
        let s = zones[k].cov + Matrix2::identity() * (radii[k] * radii[k] / F::lit(4.0));
        let d = at - zones[k].mean;
        if let (true, Some(inv)) = (radii[k] > F::zero(), inverse(&s)) {
            // −2·ln N(y; μ, S) up to a constant, split: the quadratic form and det S.
            let quad = d.dot(&(inv * d));
            fit[k] = Some((quad, s.determinant(), inv));
            best = Some(best.map_or(quad, |b: F| b.fmin_outlined(quad)));
        }
    }
    let Some(best) = best else { return };
    let mut weights = [F::zero(); MAX_SENSING_ZONES + MAX_COMM_ZONES];
    let mut total = F::zero();
    for k in 0..n {
        if let Some((quad, det, _)) = fit[k].filter(|f| f.1 > F::zero()) {
            weights[k] = (-(quad - best) / F::lit(2.0)).exp() / det.root();
            total += weights[k];
        }
    }
    for k in 0..n {
        let w = weights[k] / total;
        let (true, Some((_, _, inv))) = (w > F::zero(), fit[k]) else {
            continue;
        };
        let g = zones[k];
        let gain = g.cov * inv;
        let shift = gain * (at - g.mean);
        let post = (Matrix2::identity() - gain) * g.cov;
        // w·N(μ + shift, post) + (1 − w)·N(μ, Σ), moment-matched.
        let first = shift * w;
        let cov = post * w + g.cov * (F::one() - w) + shift * shift.transpose() * w
            - first * first.transpose();
        set_guarded(&mut zones[k], g.mean + first, &cov);
    }
}

/// c* of robot `i` (eq. 6): the distance to its farthest neighbour within `range`, 0 without.
fn c_star<F: Real>(positions: &[Vector2<F>], i: usize, range: F) -> F {
    let mut c = F::zero();
    for (j, x) in positions.iter().enumerate() {
        let d = norm(&(x - positions[i]));
        if j != i && d <= range {
            c = c.fmax_outlined(d);
        }
    }
    c
}

/// Appends the prior N(`mean`, `cov`) (symmetrised) to `beliefs`. Out of line: one copy for
/// both kinds of zone (flash).
#[inline(never)]
fn push_prior<F: Real, const N: usize>(
    beliefs: &mut Vec<Gaussian<F>, N>,
    mean: &Vector2<F>,
    cov: &Matrix2<F>,
) {
    let _ = beliefs.push(Gaussian {
        mean: *mean,
        cov: cov.symmetric_part(),
    });
}

/// Every zone's belief, and what the robots reported last tick (to see an attack's onset).
#[derive(Clone, Debug, PartialEq)]
pub struct ZoneBelief<F> {
    /// The sensing zones' beliefs, in the Config's order.
    pub sensing: Vec<Gaussian<F>, MAX_SENSING_ZONES>,
    /// The communication zones' beliefs, in the Config's order.
    pub comm: Vec<Gaussian<F>, MAX_COMM_ZONES>,
    /// Bit i: robot i's sensor was reported working last tick.
    sensor_ok: u32,
    /// Bit i: robot i's link was reported working last tick.
    link_ok: u32,
    /// Attack onsets conditioned on so far.
    pub events: u32,
}

impl<F: Real> ZoneBelief<F> {
    /// The Config's priors.
    pub fn of(config: &Config<F>) -> Self {
        let mut b = Self::empty();
        b.reset(config);
        b
    }

    /// No zones, every robot taken as unattacked (until [`Self::reset`]).
    pub const fn empty() -> Self {
        Self {
            sensing: Vec::new(),
            comm: Vec::new(),
            sensor_ok: u32::MAX,
            link_ok: u32::MAX,
            events: 0,
        }
    }

    /// Back to the Config's priors, every robot taken as unattacked.
    pub fn reset(&mut self, config: &Config<F>) {
        self.sensing.clear();
        self.comm.clear();
        for z in config.sensing_zones.iter() {
            push_prior(&mut self.sensing, &z.mean, &z.cov);
        }
        for z in config.comm_zones.iter() {
            push_prior(&mut self.comm, &z.mean, &z.cov);
        }
        self.sensor_ok = u32::MAX;
        self.link_ok = u32::MAX;
        self.events = 0;
    }

    /// Whether any zone's belief has moved from the prior.
    pub fn informed(&self) -> bool {
        self.events > 0
    }

    /// One tick's reports (module docs, "The evidence"): bit i of `sensor_ok` / `link_ok` is
    /// robot i's; `now` the positions of this tick, `before` those of the last one (`None`
    /// before the first tick: a link report then has no position to condition on).
    pub fn observe(
        &mut self,
        config: &Config<F>,
        now: &[Vector2<F>],
        before: Option<&[Vector2<F>]>,
        sensor_ok: u32,
        link_ok: u32,
    ) {
        let n = now.len().min(32);
        for i in 0..n {
            let bit = 1u32 << i;
            if self.sensor_ok & bit != 0 && sensor_ok & bit == 0 && !self.sensing.is_empty() {
                let mut radii = [F::zero(); MAX_SENSING_ZONES];
                for (r, z) in radii.iter_mut().zip(config.sensing_zones.iter()) {
                    *r = z.radius;
                }
                condition(&mut self.sensing, &radii, &now[i]);
                self.events += 1;
            }
            if let (true, Some(x)) = (
                self.link_ok & bit != 0 && link_ok & bit == 0 && !self.comm.is_empty(),
                before.filter(|b| b.len() == now.len()),
            ) {
                let c = c_star(x, i, config.comm_range);
                let mut radii = [F::zero(); MAX_COMM_ZONES];
                for (r, z) in radii.iter_mut().zip(config.comm_zones.iter()) {
                    *r = z.delta * c;
                }
                if c > F::zero() {
                    condition(&mut self.comm, &radii, &x[i]);
                    self.events += 1;
                }
            }
        }
        self.sensor_ok = sensor_ok;
        self.link_ok = link_ok;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn sample(g: &Gaussian<f64>, rng: &mut ChaCha8Rng) -> Vector2<f64> {
        let l = cholesky(&g.cov).unwrap();
        let z = Vector2::new(StandardNormal.sample(rng), StandardNormal.sample(rng));
        g.mean + l * z
    }

    fn gaussian(mx: f64, my: f64, a: f64, b: f64, c: f64) -> Gaussian<f64> {
        Gaussian {
            mean: Vector2::new(mx, my),
            cov: Matrix2::new(a, c, c, b),
        }
    }

    /// Monte Carlo mass, mean and covariance of `g` restricted to the disc.
    fn monte_carlo(
        g: &Gaussian<f64>,
        y: &Vector2<f64>,
        r: f64,
        n: usize,
    ) -> (f64, Vector2<f64>, Matrix2<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut k, mut s1, mut s2) = (0usize, Vector2::zeros(), Matrix2::zeros());
        for _ in 0..n {
            let x = sample(g, &mut rng);
            if (x - y).norm() <= r {
                k += 1;
                s1 += x;
                s2 += x * x.transpose();
            }
        }
        let kf = k as f64;
        let mean = s1 / kf;
        (kf / n as f64, mean, s2 / kf - mean * mean.transpose())
    }

    #[test]
    fn the_whole_plane_has_the_gaussians_moments() {
        let g = gaussian(1.0, -2.0, 0.3, 0.1, 0.05);
        let m = disc_moments(&g, &g.mean, 1e3).unwrap();
        assert!((m.mass - 1.0).abs() < 1e-12);
        assert!(m.first.norm() < 1e-12);
        assert!((m.second - g.cov).amax() < 1e-12);
    }

    #[test]
    fn disc_moments_match_monte_carlo() {
        // μ inside a small disc, on its edge, outside it, and a narrow far sector.
        let cases = [
            (
                gaussian(0.0, 0.0, 1.0, 0.5, 0.3),
                Vector2::new(0.3, -0.2),
                0.8,
            ),
            (
                gaussian(0.0, 0.0, 0.2, 0.6, -0.1),
                Vector2::new(1.0, 0.0),
                1.0,
            ),
            (
                gaussian(2.0, 1.0, 0.5, 0.5, 0.0),
                Vector2::new(3.5, 1.0),
                1.0,
            ),
            (
                gaussian(0.0, 0.0, 0.09, 0.04, 0.01),
                Vector2::new(0.9, 0.3),
                0.3,
            ),
        ];
        let n = 1_000_000;
        for (g, y, r) in cases {
            let m = disc_moments(&g, &y, r).unwrap();
            let (p, mean, cov) = monte_carlo(&g, &y, r, n);
            // Within 4 standard errors of the Monte Carlo estimates.
            let se = (p * (1.0 - p) / n as f64).sqrt();
            assert!(
                (m.mass - p).abs() < 4.0 * se + 1e-9,
                "mass {} vs {p}",
                m.mass
            );
            let q_mean = g.mean + m.first / m.mass;
            let q_cov = m.second / m.mass - (m.first / m.mass) * (m.first / m.mass).transpose();
            let k = p * n as f64;
            let spread = cov.amax().sqrt();
            assert!(
                (q_mean - mean).amax() < 5.0 * spread / k.sqrt(),
                "mean {q_mean} vs {mean}"
            );
            assert!(
                (q_cov - cov).amax() < 6.0 * cov.amax() / k.sqrt(),
                "cov {q_cov} vs {cov}"
            );
        }
    }

    #[test]
    fn a_centred_disc_has_the_closed_form_mass() {
        // Isotropic unit Σ, disc centred on μ: P = 1 − e^{−r²/2}.
        let g = gaussian(0.0, 0.0, 1.0, 1.0, 0.0);
        for r in [0.1, 0.5, 1.0, 2.0, 3.0] {
            let m = disc_moments(&g, &Vector2::zeros(), r).unwrap();
            assert!(
                (m.mass - (1.0 - (-r * r / 2.0f64).exp())).abs() < 1e-12,
                "r = {r}"
            );
        }
    }

    #[test]
    fn one_zone_is_conditioned_on_its_disc() {
        let prior = gaussian(0.0, 0.0, 1.0, 1.0, 0.0);
        let mut zones = [prior];
        let at = Vector2::new(1.5, 0.0);
        condition(&mut zones, &[0.5], &at);
        let m = disc_moments(&prior, &at, 0.5).unwrap();
        let mean = prior.mean + m.first / m.mass;
        assert!((zones[0].mean - mean).norm() < 1e-12);
        // The posterior mean lies in the disc, and the variance shrank.
        assert!((zones[0].mean - at).norm() < 0.5);
        assert!(zones[0].cov.trace() < 0.25 * prior.cov.trace());
    }

    #[test]
    fn an_event_is_attributed_to_the_likelier_zone() {
        let near = gaussian(0.0, 0.0, 0.25, 0.25, 0.0);
        let far = gaussian(6.0, 0.0, 0.25, 0.25, 0.0);
        let mut zones = [near, far];
        condition(&mut zones, &[0.8, 0.8], &Vector2::new(0.6, 0.0));
        assert!(
            zones[0].mean.x > 0.2,
            "the near zone moves: {}",
            zones[0].mean
        );
        assert!(
            (zones[1].mean - far.mean).norm() < 1e-6,
            "the far one stays: {}",
            zones[1].mean
        );
    }

    #[test]
    fn a_far_tail_attack_moves_the_belief_finitely() {
        let prior = gaussian(0.0, 0.0, 0.04, 0.04, 0.0);
        let mut zones = [prior];
        condition(&mut zones, &[0.5], &Vector2::new(8.0, 0.0));
        let g = zones[0];
        assert!(g.mean.iter().chain(g.cov.iter()).all(|x| x.is_finite()));
        assert!(g.mean.x > 0.1 && cholesky(&g.cov).is_some());
        // The shrink cap: no direction below MAX_SHRINK of the prior's variance.
        assert!(g.cov.symmetric_eigenvalues().min() >= MAX_SHRINK * 0.04 * (1.0 - 1e-9));
    }

    #[test]
    fn only_an_attacks_onset_is_evidence() {
        let mut config = Config::<f64>::new(2, 0.1, 1.0);
        let _ = config.sensing_zones.push(crate::model::SensingZone {
            mean: Vector2::zeros(),
            cov: Matrix2::identity(),
            radius: 1.0,
            eps: 0.1,
        });
        let mut b = ZoneBelief::of(&config);
        let now = [Vector2::new(1.0, 0.0), Vector2::new(5.0, 0.0)];
        b.observe(&config, &now, None, 0b10, u32::MAX);
        let once = b.clone();
        assert_eq!(once.events, 1);
        assert!(once.sensing[0].mean.x > 0.3);
        b.observe(&config, &now, Some(&now), 0b10, u32::MAX);
        assert_eq!(b.sensing, once.sensing, "the same damage reported again");
        b.reset(&config);
        assert_eq!(b, ZoneBelief::of(&config));
    }
}
