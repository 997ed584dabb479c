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
//! # Quadrature
//! - Radius: Gauss–Legendre on [0, b].
//! - Angle: the trapezoid rule, which converges geometrically for a smooth periodic integrand.
//!   For a Gaussian bump of angular width s, the error is about exp(−2π²(s/h)²) at spacing h.
//!
//! With the default 48 × 192 nodes, `tests` agree with:
//! - the closed form (centred isotropic: 1 − exp(−b²/2σ²)) to 1e-12;
//! - a 4× finer grid to 1e-10, on zones as tight as the built-in scenarios';
//! - 10⁶ Monte Carlo samples to within their standard error.
//!
//! # Negligible tails
//! Let d = ‖μ − y‖ − b be the distance from the disc to μ. When d > 0, the tail bound
//! P ≤ P(‖c − μ‖ ≥ d) ≤ exp(−d²/2λ_max(Σ)) holds, because ‖c − μ‖² = zᵀΣz ≤ λ_max‖z‖² and
//! ‖z‖² ~ χ²₂. When that bound is below [`NEGLIGIBLE`], the risk is written as 0 without
//! integrating.

use nalgebra::{Matrix2, Vector2};

use crate::scenario::{matrix2, Scenario};

/// Below this tail bound a probability is reported as 0 (see the module docs).
pub const NEGLIGIBLE: f64 = 1e-13;

/// The disc-probability integrator: its nodes, computed once.
#[derive(Debug, Clone)]
pub struct DiscProbability {
    /// Gauss–Legendre nodes and weights on [0, 1].
    radial: Vec<(f64, f64)>,
    /// (cos θ, sin θ) at the trapezoid nodes.
    angular: Vec<Vector2<f64>>,
}

impl Default for DiscProbability {
    /// 48 radial × 192 angular nodes.
    fn default() -> Self {
        DiscProbability::new(48, 192)
    }
}

impl DiscProbability {
    /// `n_radial` Gauss–Legendre nodes in the radius, `n_angular` trapezoid nodes in the angle.
    pub fn new(n_radial: usize, n_angular: usize) -> DiscProbability {
        let angular = (0..n_angular)
            .map(|k| {
                let th = std::f64::consts::TAU * k as f64 / n_angular as f64;
                Vector2::new(th.cos(), th.sin())
            })
            .collect();
        DiscProbability {
            radial: gauss_legendre(n_radial),
            angular,
        }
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
        let det = cov.determinant();
        let valid =
            det > 0.0 && cov[(0, 0)] > 0.0 && b.is_finite() && (mean - y).norm().is_finite();
        if !valid {
            return f64::NAN;
        }
        if b <= 0.0 {
            return 0.0;
        }
        let d = (mean - y).norm() - b;
        if d > 0.0 && (-d * d / (2.0 * lambda_max(cov))).exp() < NEGLIGIBLE {
            return 0.0;
        }
        let inv = Matrix2::new(cov[(1, 1)], -cov[(0, 1)], -cov[(1, 0)], cov[(0, 0)]) / det;
        let offset = y - mean;
        let mut total = 0.0;
        for &(t, w) in &self.radial {
            let rho = b * t;
            let ring: f64 = self
                .angular
                .iter()
                .map(|e| {
                    let v = offset + e * rho;
                    (-0.5 * v.dot(&(inv * v))).exp()
                })
                .sum();
            total += w * rho * ring;
        }
        let dtheta = std::f64::consts::TAU / self.angular.len() as f64;
        let p = total * b * dtheta / (std::f64::consts::TAU * det.sqrt());
        p.clamp(0.0, 1.0)
    }
}

/// The largest eigenvalue of a symmetric 2×2 matrix.
pub fn lambda_max(m: &Matrix2<f64>) -> f64 {
    let (a, b, c) = (m[(0, 0)], 0.5 * (m[(0, 1)] + m[(1, 0)]), m[(1, 1)]);
    0.5 * (a + c) + (0.25 * (a - c) * (a - c) + b * b).sqrt()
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
                .sensing_zones
                .iter()
                .map(|z| (Vector2::from(z.mean), matrix2(&z.cov), z.radius))
                .collect(),
            comm: s
                .comm_zones
                .iter()
                .map(|z| (Vector2::from(z.mean), matrix2(&z.cov), z.delta))
                .collect(),
            comm_range: s.comm_range,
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
                }
            })
            .collect()
    }
}

#[cfg(test)]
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

    /// The default grid against one 4× finer in each direction, on the built-in scenarios'
    /// tightest zones (Σ = 0.01 I … 0.2 I, r = 1.5) with the mean on, inside and just outside
    /// the boundary.
    #[test]
    fn the_default_grid_has_converged() {
        let (q, fine) = (DiscProbability::default(), DiscProbability::new(192, 768));
        let mut worst: f64 = 0.0;
        for s2 in [0.01, 0.05, 0.2] {
            for off in [0.0, 1.0, 1.4, 1.5, 1.6, 2.0, 2.5] {
                let (mu, y) = (Vector2::new(off, 0.3 * off), Vector2::new(0.0, 0.0));
                let cov = Matrix2::new(s2, 0.3 * s2, 0.3 * s2, 0.5 * s2);
                let (a, b) = (
                    q.probability(&mu, &cov, &y, 1.5),
                    fine.probability(&mu, &cov, &y, 1.5),
                );
                worst = worst.max((a - b).abs());
            }
        }
        assert!(worst < 1e-10, "default vs fine grid: {worst:e}");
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
