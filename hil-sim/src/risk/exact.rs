//! The exact risk a robot takes, by numerical integration (host side, std): the probability
//! that a zone's uncertain centre c ~ N(μ, Σ) lies within a distance b of the robot's position
//! y,
//!
//! ```text
//! P(‖c − y‖ ≤ b) = ∫_{‖w‖ ≤ b} N(y + w; μ, Σ) dw
//!                = ∫₀ᵇ ρ ∫₀^{2π} N(y + ρ(cos θ, sin θ); μ, Σ) dθ dρ.
//! ```
//!
//! - For a sensing zone (eq. 2) b = r: the chance of being inside the zone, bounded by ε₁
//!   through eq. 11.
//! - For a jammer (eq. 5) b = δ₂·c*: the chance of being jammed, bounded by 1 − ε₂ through
//!   eq. 13.
//!
//! The planner only enforces the linearised bounds (eqs. 10 and 12: a half-space that contains
//! the disc). This module measures the exact probability independently.
//!
//! # Quadrature: one dimension, in the Gaussian's own frame
//! Whiten: c = μ + L·z with L·Lᵀ = Σ, z ~ N(0, I), d = y − μ. The disc becomes
//! E = {z : ‖L·z − d‖ ≤ b}. Along a ray z = s·u (u = (cos θ, sin θ), s ≥ 0):
//!
//! ```text
//! ‖s·L·u − d‖² ≤ b²  ⟺  A·s² − 2B·s + C ≤ 0,
//! A = uᵀ(LᵀL)u,  B = u·(Lᵀd),  C = ‖d‖² − b²,
//! s± = (B ± √D)/A,  D = B² − A·C.
//! ```
//!
//! In polar coordinates the standard normal's radial mass is closed-form,
//! ∫ₛ₁^ₛ₂ e^(−s²/2) s ds = e^(−s₁²/2) − e^(−s₂²/2). So
//!
//! ```text
//! P = (1/2π) ∫ g(θ) dθ,   g = e^(−s₋²/2) − e^(−s₊²/2)  over the rays that meet E,
//! ```
//!
//! with s₋ taken as 0 when the ray starts inside E. Only the angle is left to integrate.
//!
//! - **μ inside or on the disc** (C ≤ 0): every ray leaves E once, and g = 1 − e^(−s₊²/2).
//!   As C → 0 it nearly vanishes where B < 0 and grows like B² where B > 0, a kink at B = 0.
//!   So the circle is split into two half circles at the directions with B = 0, and each is
//!   integrated like a sector (next item).
//! - **μ outside the disc** (C > 0): the rays meeting E fill one sector. D = uᵀMu with
//!   M = (Lᵀd)(Lᵀd)ᵀ − C·LᵀL, which is indefinite (det M = −det(LᵀL)·b²·C < 0). So D ≥ 0 on
//!   |2θ − 2α| ≤ β, where uᵀMu = p + q·cos(2θ − 2α) and β = acos(−p/q). The sector is the one
//!   with B > 0. At its ends g ∝ √D has square-root zeros. The substitution
//!   θ = θ_m + h·sin φ multiplies the integrand by h·cos φ, which makes it smooth, and
//!   Gauss–Legendre in φ then converges fast.
//!
//! Each evaluation costs one square root and one or two exponentials (`expm1` where the two
//! terms are close). The default 160 Gauss–Legendre nodes per sector (320 for μ inside) are
//! far fewer exponentials than the 48 × 192 2-D grid this replaced (docs/PERFORMANCE.md
//! has the measured cost). 96 nodes already give
//! 1e-10 except with μ within 1e-6 of the boundary of a disc 8 σ_min wide.
//!
//! `tests` check the result against:
//! - the closed form (centred isotropic: 1 − exp(−b²/2σ²)), to 1e-12;
//! - a fine 2-D quadrature (Gauss–Legendre in the radius × trapezoid in the angle, around y),
//!   to 1e-10, including means within 1e-6 of the boundary;
//! - 10⁶ Monte Carlo samples, within their standard error.
//!
//! # Negligible tails
//! Let d = ‖μ − y‖ − b be the distance from the disc to μ. When d > 0, the tail bound
//! P ≤ P(‖c − μ‖ ≥ d) ≤ exp(−d²/2λ_max(Σ)) holds, because ‖c − μ‖² = zᵀΣz ≤ λ_max‖z‖² and
//! ‖z‖² ~ χ²₂. When that bound is below [`NEGLIGIBLE`], the risk is written as 0 without
//! integrating.

use nalgebra::{Matrix2, Vector2};

use crate::mission::matrix2;
use crate::scenario::Scenario;

/// Below this tail bound a probability is reported as 0 (see the module docs).
pub const NEGLIGIBLE: f64 = 1e-13;

/// The disc-probability integrator: its nodes, computed once.
#[derive(Debug, Clone)]
pub struct DiscProbability {
    /// Gauss–Legendre (sin φ, weight · π · cos φ) for φ ∈ [−π/2, π/2].
    sector: Vec<(f64, f64)>,
}

impl Default for DiscProbability {
    /// 160 Gauss–Legendre nodes per sector.
    fn default() -> Self {
        DiscProbability::new(160)
    }
}

impl DiscProbability {
    /// `n` Gauss–Legendre nodes per sector of rays (module docs).
    pub fn new(n: usize) -> DiscProbability {
        let sector = gauss_legendre(n)
            .into_iter()
            .map(|(t, w)| {
                let phi = std::f64::consts::PI * (t - 0.5);
                (phi.sin(), w * std::f64::consts::PI * phi.cos())
            })
            .collect();
        DiscProbability { sector }
    }

    /// P(‖c − y‖ ≤ b) for c ~ N(μ, Σ); Σ symmetric positive definite. NaN when Σ is not
    /// positive definite or an input is not finite; 0 for b ≤ 0.
    pub fn probability(
        &self,
        mean: &Vector2<f64>,
        cov: &Matrix2<f64>,
        y: &Vector2<f64>,
        b: f64,
    ) -> f64 {
        let valid =
            b.is_finite() && (mean - y).norm().is_finite() && cov.iter().all(|v| v.is_finite());
        let Some(chol) = valid.then(|| cov.symmetric_part().cholesky()).flatten() else {
            return f64::NAN;
        };
        if b <= 0.0 {
            return 0.0;
        }
        let gap = (mean - y).norm() - b;
        if gap > 0.0 && (-gap * gap / (2.0 * cov.symmetric_eigenvalues().max())).exp() < NEGLIGIBLE
        {
            return 0.0;
        }
        let l = chol.l();
        let d = y - mean;
        let (g, v, c) = (
            l.transpose() * l,
            l.transpose() * d,
            d.norm_squared() - b * b,
        );
        // The radial mass of one ray, e^(−s₋²/2) − e^(−s₊²/2) (module docs).
        let ray = |u: Vector2<f64>| -> f64 {
            let (a, bb) = (u.dot(&(g * u)), u.dot(&v));
            let disc = (bb * bb - a * c).max(0.0);
            let root = disc.sqrt();
            let hi = (bb + root) / a;
            if c <= 0.0 {
                -(-0.5 * hi * hi).exp_m1()
            } else {
                let lo = (bb - root) / a;
                // s₊² − s₋² = 4·B·√D / A².
                (-0.5 * lo * lo).exp() * -(-2.0 * bb * root / (a * a)).exp_m1()
            }
        };
        // ∫ g over the sector centre ± half, by θ = centre + half·sin φ (module docs).
        let sector = |centre: f64, half: f64| -> f64 {
            let sum: f64 = self
                .sector
                .iter()
                .map(|&(sin_phi, w)| {
                    let th = centre + half * sin_phi;
                    w * ray(Vector2::new(th.cos(), th.sin()))
                })
                .sum();
            sum * half / std::f64::consts::TAU
        };
        let p = if c <= 0.0 {
            // Two half circles split where B = u·v = 0: g has a kink there as C → 0.
            let centre = v.y.atan2(v.x);
            let half = std::f64::consts::FRAC_PI_2;
            sector(centre, half) + sector(centre + std::f64::consts::PI, half)
        } else {
            let m = v * v.transpose() - g * c;
            let (p0, p1, p2) = (
                0.5 * (m[(0, 0)] + m[(1, 1)]),
                0.5 * (m[(0, 0)] - m[(1, 1)]),
                m[(0, 1)],
            );
            let q = p1.hypot(p2);
            let mut centre = 0.5 * p2.atan2(p1);
            if Vector2::new(centre.cos(), centre.sin()).dot(&v) < 0.0 {
                centre += std::f64::consts::PI;
            }
            sector(centre, 0.5 * (-p0 / q).clamp(-1.0, 1.0).acos())
        };
        p.clamp(0.0, 1.0)
    }
}

/// Gauss–Legendre nodes and weights on [0, 1]: Newton's method on P_n from the Chebyshev guess.
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-15 {
                    break;
                }
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            (0.5 * (x + 1.0), 0.5 * w)
        })
        .collect()
}

/// One robot's exact risk at one tick, for the position its command leads to.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotRisk {
    /// Per sensing zone: P(inside the zone), to compare with ε₁.
    pub sensing: Vec<f64>,
    /// Per comm zone: P(jammed) = P(a < δ₂·c*), to compare with 1 − ε₂; 0 without neighbours.
    pub comm: Vec<f64>,
    /// With a standoff: max over the targets of P(‖y − x_j‖ ≤ d_s), x_j ~ the filter's
    /// prediction N(μ_j, A_j) one period ahead (the planner's standoff centre), to compare
    /// with ε_s ([`standoff_risk`]); `None` without one.
    pub standoff: Option<f64>,
}

/// The standoff's exact risk at `y`: max over the targets' predicted position Gaussians
/// (μ_j, A_j) of P(‖y − x_j‖ ≤ d_s); 0 without targets.
pub fn standoff_risk(
    q: &DiscProbability,
    targets: &[(Vector2<f64>, Matrix2<f64>)],
    y: &Vector2<f64>,
    d_s: f64,
) -> f64 {
    targets
        .iter()
        .map(|(mu, cov)| q.probability(mu, cov, y, d_s))
        .fold(0.0, f64::max)
}

/// The zones as the planner knows them: N(μ, Σ) and the disc's size.
#[derive(Debug, Clone)]
pub struct KnownZones {
    /// Sensing zones: (μ, Σ, r).
    pub sensing: Vec<(Vector2<f64>, Matrix2<f64>, f64)>,
    /// Comm zones: (μ, Σ, δ₂).
    pub comm: Vec<(Vector2<f64>, Matrix2<f64>, f64)>,
    /// Neighbours are robots within this range at the current positions (m).
    pub comm_range: f64,
}

impl KnownZones {
    /// The zones of a scenario as written (the planner's knowledge, not the world's truth).
    pub fn of(s: &Scenario) -> KnownZones {
        KnownZones {
            sensing: s
                .mission
                .sensing_zones
                .iter()
                .map(|z| (Vector2::from(z.mean), matrix2(&z.cov), z.radius))
                .collect(),
            comm: s
                .mission
                .comm_zones
                .iter()
                .map(|z| (Vector2::from(z.mean), matrix2(&z.cov), z.delta))
                .collect(),
            comm_range: s.mission.comm_range,
        }
    }

    /// The exact risk of every robot at its `next` position. Neighbours are the robots within
    /// `comm_range` of each other at `seen`, the positions the planner saw (as sent, in cm),
    /// and c* is the farthest neighbour at the next positions: the planner's own eq. 13. The
    /// neighbour test must use what the planner saw: a robot 8.003 m away that the wire
    /// rounds to 8.00 m is a neighbour to the planner, and c* jumps with it.
    pub fn risk(
        &self,
        q: &DiscProbability,
        seen: &[Vector2<f64>],
        next: &[Vector2<f64>],
    ) -> Vec<RobotRisk> {
        let range2 = self.comm_range * self.comm_range;
        (0..seen.len())
            .map(|i| {
                let y = next[i];
                let c_star = (0..seen.len())
                    .filter(|&j| j != i && (seen[i] - seen[j]).norm_squared() <= range2)
                    .map(|j| (y - next[j]).norm())
                    .fold(None, |m: Option<f64>, c| Some(m.map_or(c, |m| m.max(c))));
                RobotRisk {
                    sensing: self
                        .sensing
                        .iter()
                        .map(|(mu, cov, r)| q.probability(mu, cov, &y, *r))
                        .collect(),
                    comm: self
                        .comm
                        .iter()
                        .map(|(mu, cov, delta)| match c_star {
                            Some(c) => q.probability(mu, cov, &y, delta * c),
                            None => 0.0,
                        })
                        .collect(),
                    standoff: None,
                }
            })
            .collect()
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp, reason = "far zones give exactly 0")]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn centred_isotropic_matches_the_closed_form() {
        let q = DiscProbability::default();
        for s2 in [0.01, 0.05, 0.2, 1.0] {
            for b in [0.05, 0.3, 1.0, 2.5] {
                let p = q.probability(
                    &Vector2::zeros(),
                    &(Matrix2::identity() * s2),
                    &Vector2::zeros(),
                    b,
                );
                let want = 1.0 - (-b * b / (2.0 * s2)).exp();
                assert!((p - want).abs() < 1e-12, "σ² {s2}, b {b}: {p} vs {want}");
            }
        }
    }

    /// The reference: a 2-D quadrature around y, Gauss–Legendre in the radius (`n_r` nodes)
    /// and the trapezoid rule in the angle (`n_t`), of the density itself.
    fn reference(mu: &Vector2<f64>, cov: &Matrix2<f64>, y: &Vector2<f64>, b: f64) -> f64 {
        let (n_r, n_t) = (256, 2048);
        let inv = cov.try_inverse().unwrap();
        let norm = 1.0 / (std::f64::consts::TAU * cov.determinant().sqrt());
        let mut total = 0.0;
        for (t, w) in gauss_legendre(n_r) {
            let rho = b * t;
            let ring: f64 = (0..n_t)
                .map(|k| {
                    let th = std::f64::consts::TAU * k as f64 / n_t as f64;
                    let v = y + Vector2::new(th.cos(), th.sin()) * rho - mu;
                    (-0.5 * v.dot(&(inv * v))).exp()
                })
                .sum();
            total += w * rho * ring * std::f64::consts::TAU / n_t as f64;
        }
        norm * b * total
    }

    /// The 1-D method against the fine 2-D reference. The cases are the built-in scenarios'
    /// zones (Σ = 0.01 I … 0.3 I, anisotropic up to 15:1, rotated, r = 1.5) with the mean
    /// inside, on (to 1e-6) and outside the disc boundary, and jamming discs of other radii.
    #[test]
    fn the_one_dimensional_quadrature_matches_a_fine_two_dimensional_one() {
        let q = DiscProbability::default();
        let mut worst: f64 = 0.0;
        let mut cases = 0;
        for (sx, sy, rot) in [
            (0.05, 0.05, 0.0),
            (0.3, 0.02, 0.0),
            (0.2, 0.2, 0.0),
            (0.01, 0.15, 0.7),
        ] {
            let (c, s) = (f64::cos(rot), f64::sin(rot));
            let r = Matrix2::new(c, -s, s, c);
            let cov = r * Matrix2::new(sx, 0.0, 0.0, sy) * r.transpose();
            for b in [1.5, 0.8, 3.2] {
                for dist in [
                    0.0,
                    0.3,
                    0.9 * b,
                    b - 1e-6,
                    b,
                    b + 1e-6,
                    b + 0.2,
                    b + 0.6,
                    b + 1.2,
                ] {
                    for dir in [0.0, 1.1, 2.5] {
                        let y = Vector2::new(0.4, -0.2);
                        let mu = y + Vector2::new(f64::cos(dir), f64::sin(dir)) * dist;
                        let (a, want) =
                            (q.probability(&mu, &cov, &y, b), reference(&mu, &cov, &y, b));
                        worst = worst.max((a - want).abs());
                        cases += 1;
                    }
                }
            }
        }
        assert!(worst < 1e-10, "1-D vs 2-D over {cases} cases: {worst:e}");
    }

    #[test]
    fn off_centre_correlated_matches_monte_carlo() {
        let q = DiscProbability::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mu = Vector2::new(1.0, -0.5);
        let cov = Matrix2::new(0.4, 0.15, 0.15, 0.2);
        let l = cov.cholesky().expect("PD").l();
        let (y, b, n) = (Vector2::new(0.4, 0.1), 0.8, 1_000_000);
        let hits = (0..n)
            .filter(|_| {
                let z = Vector2::new(
                    StandardNormal.sample(&mut rng),
                    StandardNormal.sample(&mut rng),
                );
                (mu + l * z - y).norm() <= b
            })
            .count();
        let mc = hits as f64 / n as f64;
        let p = q.probability(&mu, &cov, &y, b);
        // Standard error √(p(1−p)/n) ≤ 5e-4: allow 5 of them.
        assert!(
            (mc - p).abs() < 2.5e-3,
            "quadrature {p} vs Monte Carlo {mc}"
        );
    }

    #[test]
    fn far_zones_are_zero_and_bad_inputs_are_nan() {
        let q = DiscProbability::default();
        let cov = Matrix2::identity() * 0.05;
        let far = q.probability(&Vector2::new(10.0, 0.0), &cov, &Vector2::zeros(), 1.5);
        assert_eq!(far, 0.0);
        // Just inside the cut-off the integral itself is tiny but computed.
        let near = q.probability(&Vector2::new(3.0, 0.0), &cov, &Vector2::zeros(), 1.5);
        assert!(near > 0.0 && near < 1e-9, "{near}");
        assert!(q
            .probability(&Vector2::zeros(), &Matrix2::zeros(), &Vector2::zeros(), 1.0)
            .is_nan());
        assert!(q
            .probability(&Vector2::new(f64::NAN, 0.0), &cov, &Vector2::zeros(), 1.0)
            .is_nan());
        assert_eq!(
            q.probability(&Vector2::zeros(), &cov, &Vector2::zeros(), 0.0),
            0.0
        );
    }

    #[test]
    fn a_robot_without_neighbours_cannot_be_jammed() {
        let zones = KnownZones {
            sensing: vec![],
            comm: vec![(Vector2::zeros(), Matrix2::identity() * 0.05, 0.4)],
            comm_range: 5.0,
        };
        let q = DiscProbability::default();
        let current = [Vector2::new(0.1, 0.0), Vector2::new(9.0, 0.0)];
        let risk = zones.risk(&q, &current, &current);
        assert_eq!(risk[0].comm, vec![0.0]);
        // In range: jammed with certainty when sitting on the jammer, c* = 2 m.
        let current = [Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0)];
        let risk = zones.risk(&q, &current, &current);
        assert!(risk[0].comm[0] > 0.99, "{:?}", risk[0]);
    }
}
