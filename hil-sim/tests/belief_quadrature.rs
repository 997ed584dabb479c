//! The belief's disc quadrature (`planner::belief::disc_moments`, 32 nodes, the planner's)
//! against the exact-risk integrator (`hil_sim::risk::exact::DiscProbability`, 160 nodes per
//! sector): the same probability P(‖c − y‖ ≤ b), on 3000 random zones and discs (μ inside,
//! near the edge, outside, far out), in f64 and in f32. The fixed midpoint rule meets the
//! integrand's kink at B = 0 when μ is near the disc's edge (exact.rs splits the circle there;
//! the planner's rule does not): the bounds below are what it measured, with a margin
//! (docs/EXPERIMENTS.md, "Attack-informed zone belief").

#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: f64 inputs rounded to f32 on purpose, a quantile's index"
)]

use hil_sim::risk::exact::DiscProbability;
use nalgebra::{Matrix2, Vector2};
use planner::belief::{disc_moments, Gaussian};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The p-quantile of `v` (sorted in place).
fn quantile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

#[test]
fn the_disc_mass_is_the_exact_risk_quadratures_probability() {
    let exact = DiscProbability::default();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut e64, mut e32) = (Vec::new(), Vec::new());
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
        e64.push((m.mass - p).abs());
        let g32 = Gaussian {
            mean: g.mean.map(|v| v as f32),
            cov: g.cov.map(|v| v as f32),
        };
        let m32 = disc_moments(&g32, &y.map(|v| v as f32), r as f32).expect("positive definite");
        e32.push((f64::from(m32.mass) - p).abs());
    }
    let (p50, p90, max) = (
        quantile(&mut e64, 0.5),
        quantile(&mut e64, 0.9),
        quantile(&mut e64, 1.0),
    );
    let max32 = quantile(&mut e32, 1.0);
    eprintln!("f64 |error| p50 {p50:e} p90 {p90:e} max {max:e}; f32 max {max32:e}");
    assert!(p50 < 1e-9, "f64 median {p50:e}");
    assert!(p90 < 1e-9, "f64 p90 {p90:e}");
    assert!(max < 1e-2, "f64 max {max:e}");
    assert!(max32 < 1e-2, "f32 max {max32:e}");
}
