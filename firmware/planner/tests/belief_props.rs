//! The zone belief (`planner::belief`) under random priors, discs and attacks, most of them far
//! out in the prior's tail: Σ stays symmetric positive definite and every value finite, in f32
//! and f64; and with the posterior the zone's constraint implies the prior's
//! (`planner::risk`, "The posterior").

use nalgebra::{Matrix2, Vector2};
use planner::belief::{condition, Gaussian};
use planner::model::SensingZone;
use planner::risk::RiskZone;
use planner::Real;
use proptest::prelude::*;

/// A prior from a lower-triangular factor with positive diagonal: 0.03 to 10 m std along
/// each axis, condition number below about 10⁶ (what a Config's validation accepts).
fn prior() -> impl Strategy<Value = Gaussian<f64>> {
    (
        -50.0..50.0f64,
        -50.0..50.0f64,
        -1.5..1.0f64,
        -1.5..1.0f64,
        -0.9..0.9f64,
    )
        .prop_map(|(x, y, a, b, c)| {
            let (l11, l22) = (10f64.powf(a), 10f64.powf(b));
            let l = Matrix2::new(l11, 0.0, c * l11.min(l22), l22);
            Gaussian {
                mean: Vector2::new(x, y),
                cov: (l * l.transpose()).symmetric_part(),
            }
        })
}

/// An attack `dist` prior standard deviations (of the larger axis) away, up to 10⁴.
fn attack() -> impl Strategy<Value = (f64, f64, f64)> {
    (0.0..std::f64::consts::TAU, -1.0..4.0f64, 0.01..5.0f64)
        .prop_map(|(angle, lg, radius)| (angle, 10f64.powf(lg), radius))
}

fn cast<F: Real>(g: &Gaussian<f64>) -> Gaussian<F> {
    Gaussian {
        mean: g.mean.map(F::lit),
        cov: g.cov.map(F::lit),
    }
}

/// Symmetric, positive definite (both leading minors > 0), finite.
fn healthy<F: Real>(g: &Gaussian<F>) -> bool {
    let c = &g.cov;
    g.mean.iter().chain(c.iter()).all(|x| x.finite())
        && c[(0, 1)] == c[(1, 0)]
        && c[(0, 0)] > F::zero()
        && c.determinant() > F::zero()
}

fn run<F: Real>(zones: &[Gaussian<f64>], attacks: &[(f64, f64, f64)]) -> bool {
    let mut beliefs: Vec<Gaussian<F>> = zones.iter().map(cast).collect();
    for &(angle, dist, radius) in attacks {
        let g = &zones[0];
        let spread = g.cov.symmetric_eigenvalues().max().sqrt();
        let at = g.mean + Vector2::new(angle.cos(), angle.sin()) * (dist * spread);
        let radii = vec![F::lit(radius); beliefs.len()];
        condition(&mut beliefs, &radii, &at.map(F::lit));
        if !beliefs.iter().all(healthy) {
            return false;
        }
    }
    true
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn the_belief_stays_positive_definite_and_finite(
        zones in proptest::collection::vec(prior(), 1..=4),
        attacks in proptest::collection::vec(attack(), 1..12),
    ) {
        prop_assert!(run::<f64>(&zones, &attacks), "f64");
        prop_assert!(run::<f32>(&zones, &attacks), "f32");
    }

    /// With any posterior, the soft-minimum term is below the prior's and the posterior's own,
    /// so `term − r ≥ 0` implies the prior's eq. 11 and with it eq. 8's bound under the prior.
    #[test]
    fn the_posterior_term_implies_the_priors(
        p in prior(),
        q in prior(),
        y in (-60.0..60.0f64, -60.0..60.0f64),
    ) {
        let zone = RiskZone::sensing(&SensingZone { mean: p.mean, cov: p.cov, radius: 0.5, eps: 0.1 });
        let informed = RiskZone { posterior: Some(q), ..zone };
        let alone = RiskZone { mean: q.mean, cov: q.cov, ..zone };
        let y = Vector2::new(y.0, y.1);
        let m = informed.term(&y);
        prop_assert!(m <= zone.term(&y) && m <= alone.term(&y));
        prop_assert!(m >= zone.term(&y).min(alone.term(&y)) - planner::risk::SOFT_MIN_WIDTH / 2.0 - 1e-12);
        let bound = informed.probability_bound(&y, 0.5);
        prop_assert!(bound >= zone.probability_bound(&y, 0.5));
    }
}
