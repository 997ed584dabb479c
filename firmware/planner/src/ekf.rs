//! One extended Kalman filter per target.
//!
//! State `[x, y, vx, vy]` (m, m/s). Prediction over Δt (s):
//!
//! ```text
//! constant velocity:  F = [[I, Δt·I], [0, I]]      random walk:  F = I
//! x⁻ = F x,   P⁻ = F P Fᵀ + q·(Δt/dt)·I
//! ```
//!
//! so `q` is the process noise added per tick of the configured period `dt`.
//!
//! Update with one range–bearing measurement `z = [ρ, β]` from a robot at `r`: the
//! measurement function, Jacobian and information come from [`crate::measurement`], so the
//! filter and the planning objective use the same sensor model. The bearing innovation is
//! wrapped to (−π, π]. The covariance update is Joseph's form,
//!
//! ```text
//! K = P Hᵀ (H P Hᵀ + R)⁻¹,    P⁺ = (I − K H) P (I − K H)ᵀ + K R Kᵀ,
//! ```
//!
//! which stays symmetric positive semi-definite under rounding; the result is symmetrised.
//! No measurement means a prediction-only step.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Matrix4x2, Vector2, Vector4};

use crate::measurement::{information, jacobian, predict, wrap_angle, GEOMETRY_EPS};
use crate::model::{MotionModel, SensorModel, TargetPrior};
use crate::problem::inverse2;
use crate::Real;

/// A target's estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetFilter<F> {
    /// State mean [x, y, vx, vy] (m, m/s).
    pub mean: Vector4<F>,
    /// State covariance (4×4, symmetric).
    pub cov: Matrix4<F>,
}

impl<F: Real> TargetFilter<F> {
    /// The filter at its prior (the covariance symmetrised).
    pub fn new(prior: &TargetPrior<F>) -> Self {
        Self {
            mean: prior.mean,
            cov: prior.cov.symmetric_part(),
        }
    }

    /// Position estimate (m).
    pub fn position(&self) -> Vector2<F> {
        Vector2::new(self.mean[0], self.mean[1])
    }

    /// Position block of the covariance (m²).
    pub fn position_cov(&self) -> Matrix2<F> {
        self.cov.fixed_view::<2, 2>(0, 0).into_owned()
    }

    /// Trace of the position block (m²), the quantity eq. 14a minimises.
    pub fn position_trace(&self) -> F {
        self.cov[(0, 0)] + self.cov[(1, 1)]
    }

    /// The estimate predicted `elapsed` seconds ahead (q scaled by elapsed/period).
    pub fn predicted(&self, elapsed: F, period: F, motion: MotionModel, q: F) -> Self {
        let mut f = Matrix4::identity();
        if motion == MotionModel::ConstantVelocity {
            f[(0, 2)] = elapsed;
            f[(1, 3)] = elapsed;
        }
        let noise = Matrix4::identity() * (q * elapsed / period);
        let cov = f * self.cov * f.transpose() + noise;
        Self {
            mean: f * self.mean,
            cov: cov.symmetric_part(),
        }
    }

    /// Applies one range–bearing measurement from a robot at `robot`. Returns `false` (and
    /// leaves the estimate unchanged) if the innovation covariance is singular or the result
    /// would not be finite.
    pub fn update(
        &mut self,
        sensor: &SensorModel<F>,
        robot: &Vector2<F>,
        range: F,
        bearing: F,
    ) -> bool {
        let target = self.position();
        let p = robot - target;
        let (hr, hb) = jacobian(&p);
        let mut h = Matrix2x4::zeros();
        h[(0, 0)] = hr.x;
        h[(0, 1)] = hr.y;
        h[(1, 0)] = hb.x;
        h[(1, 1)] = hb.y;
        let d = (p.norm_squared() + F::lit(GEOMETRY_EPS)).root();
        let (a, b) = information(sensor, d);
        let r = Matrix2::new(F::one() / a, F::zero(), F::zero(), F::one() / b);
        let zhat = predict(robot, &target);
        let innovation = Vector2::new(range - zhat.x, wrap_angle(bearing - zhat.y));
        let pht: Matrix4x2<F> = self.cov * h.transpose();
        let s = h * pht + r;
        let Some(s_inv) = inverse2(&s) else {
            return false;
        };
        let k = pht * s_inv;
        let ikh = Matrix4::identity() - k * h;
        let cov = ikh * self.cov * ikh.transpose() + k * r * k.transpose();
        let mean = self.mean + k * innovation;
        if !(mean.iter().all(|v| v.finite()) && cov.iter().all(|v| v.finite())) {
            return false;
        }
        self.mean = mean;
        self.cov = cov.symmetric_part();
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn sensor() -> SensorModel<f64> {
        SensorModel::default()
    }

    fn min_eigenvalue(m: &Matrix4<f64>) -> f64 {
        m.symmetric_eigenvalues().min()
    }

    /// 10⁴ random predict/update steps, including robots on top of the target and absurd
    /// measurements: the covariance stays symmetric and positive semi-definite.
    #[test]
    fn covariance_stays_symmetric_psd_over_10k_random_updates() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut f = TargetFilter::new(&TargetPrior {
            mean: Vector4::new(0.0, 0.0, 0.1, 0.0),
            cov: Matrix4::identity(),
        });
        for step in 0..10_000 {
            if step % 3 == 0 {
                f = f.predicted(
                    0.1,
                    0.1,
                    MotionModel::ConstantVelocity,
                    rng.random_range(0.0..0.05),
                );
            }
            let robot = if step % 97 == 0 {
                f.position()
            } else {
                f.position()
                    + Vector2::new(rng.random_range(-8.0..8.0), rng.random_range(-8.0..8.0))
            };
            let range = rng.random_range(0.0..20.0);
            let bearing = rng.random_range(-10.0..10.0);
            f.update(&sensor(), &robot, range, bearing);
            let asym = (f.cov - f.cov.transpose()).amax();
            assert!(asym == 0.0, "asymmetric by {asym} at step {step}");
            let lmin = min_eigenvalue(&f.cov);
            assert!(
                lmin >= -1e-12 * f.cov.amax(),
                "min eigenvalue {lmin} at step {step}"
            );
        }
    }

    /// A target moving in a straight line, seen by two robots with the sensor model's noise:
    /// the position error ends small and the trace shrinks far below the prior.
    #[test]
    fn straight_line_target_estimate_converges() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let s = sensor();
        let dt = 0.1;
        let truth0 = Vector4::new(0.0, 0.0, 0.5, 0.2);
        let mut f = TargetFilter::new(&TargetPrior {
            mean: Vector4::new(1.0, -1.0, 0.0, 0.0),
            cov: Matrix4::identity() * 4.0,
        });
        let robots = [Vector2::new(-2.0, 1.0), Vector2::new(3.0, -2.0)];
        let mut err = 0.0;
        for k in 0..400 {
            let t = k as f64 * dt;
            let truth = Vector2::new(truth0[0] + truth0[2] * t, truth0[1] + truth0[3] * t);
            if k > 0 {
                f = f.predicted(dt, dt, MotionModel::ConstantVelocity, 1e-4);
            }
            for r in &robots {
                let r = r + truth * 0.9; // the robots follow along
                let z = predict(&r, &truth);
                let d = ((r - truth).norm_squared() + GEOMETRY_EPS).sqrt();
                let (a, b) = information(&s, d);
                let zr = z.x + Normal::new(0.0, (1.0 / a).sqrt()).unwrap().sample(&mut rng);
                let zb = z.y + Normal::new(0.0, (1.0 / b).sqrt()).unwrap().sample(&mut rng);
                assert!(f.update(&s, &r, zr, zb));
            }
            err = (f.position() - truth).norm();
        }
        assert!(err < 0.1, "final position error {err}");
        // The prior trace was 8 m².
        assert!(
            f.position_trace() < 0.05,
            "final trace {}",
            f.position_trace()
        );
        let vel = Vector2::new(f.mean[2], f.mean[3]);
        assert!(
            (vel - Vector2::new(0.5, 0.2)).norm() < 0.1,
            "velocity {vel:?}"
        );
    }

    #[test]
    fn bearing_innovation_is_wrapped() {
        // Target due west (bearing π); a measurement of −π + 0.01 is 0.01 away, not 2π.
        let s = sensor();
        let mut f = TargetFilter::new(&TargetPrior {
            mean: Vector4::new(-5.0, 0.0, 0.0, 0.0),
            cov: Matrix4::identity() * 0.5,
        });
        let before = f.position();
        assert!(f.update(&s, &Vector2::zeros(), 5.0, -core::f64::consts::PI + 0.01));
        assert!(
            (f.position() - before).norm() < 0.1,
            "moved {:?}",
            f.position() - before
        );
    }
}
