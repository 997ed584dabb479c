//! The belief's disc quadrature (`planner::belief::disc_moments`, 32 nodes, the planner's)
//! against the exact-risk integrator (`hil_sim::risk::exact::DiscProbability`, 160 nodes per
//! sector): the same probability P(‖c − y‖ ≤ b), on random zones and discs (μ inside, near the
//! edge, outside, far out), in f64 and in f32.

use hil_sim::risk::exact::DiscProbability;
use nalgebra::{Matrix2, Vector2};
use planner::belief::{disc_moments, Gaussian};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn the_disc_mass_is_the_exact_risk_quadratures_probability() {
    let exact = DiscProbability::default();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut worst64, mut worst32) = (0.0f64, 0.0f64);
    for _ in 0..3000 {
        let a: f64 = rng.random_range(0.01..1.0);
        let b: f64 = rng.random_range(0.01..1.0);
        let c: f64 = rng.random_range(-0.9..0.9) * (a * b).sqrt();
        let g = Gaussian {
            mean: Vector2::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)),
            cov: Matrix2::new(a, c, c, b),
        };
        let y = Vector2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
        let r: f64 = rng.random_range(0.05..3.0);
        let p = exact.probability(&g.mean, &g.cov, &y, r);
        let m = disc_moments(&g, &y, r).expect("positive definite");
        worst64 = worst64.max((m.mass - p).abs());
        let g32 = Gaussian {
            mean: g.mean.map(|v| v as f32),
            cov: g.cov.map(|v| v as f32),
        };
        let m32 = disc_moments(&g32, &y.map(|v| v as f32), r as f32).expect("positive definite");
        worst32 = worst32.max((f64::from(m32.mass) - p).abs());
    }
    assert!(worst64 < 1e-6, "f64: {worst64:e}");
    assert!(worst32 < 1e-4, "f32: {worst32:e}");
}
