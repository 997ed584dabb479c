//! The world's randomness: separate ChaCha8 streams of the run's seed, and the Gaussian draws
//! made from them.

use nalgebra::{Cholesky, Matrix2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// ChaCha streams of the run's seed.
pub(super) const STREAM_ZONES: u64 = 1;
pub(super) const STREAM_PRIORS: u64 = 2;
pub(super) const STREAM_SENSOR: u64 = 3;
pub(super) const STREAM_TARGETS: u64 = 4;

pub(super) fn stream(seed: u64, k: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(k);
    r
}

pub(super) fn normal2(rng: &mut ChaCha8Rng) -> Vector2<f64> {
    Vector2::new(StandardNormal.sample(rng), StandardNormal.sample(rng))
}

/// A draw from N(mean, cov); `cov` is positive definite (validated with the scenario).
pub(super) fn gaussian2(rng: &mut ChaCha8Rng, mean: [f64; 2], cov: &[[f64; 2]; 2]) -> Vector2<f64> {
    let m = Matrix2::new(cov[0][0], cov[0][1], cov[1][0], cov[1][1]);
    let l = Cholesky::new(m)
        .map(|c| c.l())
        .unwrap_or_else(Matrix2::zeros);
    Vector2::from(mean) + l * normal2(rng)
}

/// `mean + k·L·u` (LLᵀ = `cov`) with u a uniform direction, that of the draw [`gaussian2`]
/// would make from the same stream: a point at Mahalanobis distance k from the mean.
pub(super) fn offset2(
    rng: &mut ChaCha8Rng,
    mean: [f64; 2],
    cov: &[[f64; 2]; 2],
    k: f64,
) -> Vector2<f64> {
    let m = Matrix2::new(cov[0][0], cov[0][1], cov[1][0], cov[1][1]);
    let l = Cholesky::new(m)
        .map(|c| c.l())
        .unwrap_or_else(Matrix2::zeros);
    let z = normal2(rng);
    Vector2::from(mean) + l * z * (k / z.norm().max(f64::MIN_POSITIVE))
}
