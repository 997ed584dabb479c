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
//! measurement function h, its Jacobian H and the noise R(d) come from [`crate::measurement`],
//! so the filter and the planning objective use the same sensor model. The bearing innovation
//! is wrapped to (−π, π].
//!
//! # The iterated update (Gauss–Newton on the posterior)
//! The paper says "EKF"; its one-shot update linearises h once, at the prior mean x̂. That
//! fails where the planner takes its robots: a robot a few centimetres from the true target
//! but tens of centimetres from x̂ sees a bearing up to π away from the predicted one, and the
//! linear step (a straight tangential move standing in for a rotation about the robot) lands
//! farther from the robot each update while P shrinks as if the model held. Over fig3 seeds
//! 0–19 (paper formulation) the error was then 5.3× the trace and 22 % of target-ticks were
//! beyond the 99 % NEES bound (docs/EXPERIMENTS.md, "A consistent estimate").
//!
//! The update here is the iterated EKF: Gauss–Newton steps on the MAP cost
//!
//! ```text
//! J(x) = (x − x̂)ᵀ P⁻¹ (x − x̂) + (z − h(x))ᵀ R⁻¹ (z − h(x)),
//! ```
//!
//! each linearised at the last iterate xᵢ (x₀ = x̂), with Hᵢ = H(xᵢ) and Rᵢ = R(d(xᵢ)):
//!
//! ```text
//! Kᵢ   = P Hᵢᵀ (Hᵢ P Hᵢᵀ + Rᵢ)⁻¹
//! xᵢ₊₁ = x̂ + Kᵢ (z − h(xᵢ) − Hᵢ (x̂ − xᵢ))
//! ```
//!
//! (the residual z − h(xᵢ) wrapped in its bearing). One step is the EKF; the fixed point is a
//! stationary point of J (with R frozen at it).
//!
//! The bearing's noise is widened by the target's radial uncertainty about the robot. The
//! bearing fixes the target's offset across the line of sight to d_true·δβ, where d_true is
//! the true distance, not the linearisation's d. With the radial variance σ_a² of the target
//! about the robot, E(d_true²) = d² + σ_a², so the bearing variance that covers the offset is
//!
//! ```text
//! R_β = (1 + σ_a²/d²) / b(d),    σ_a² = (1/(nᵀ P n) + a(d))⁻¹,   n = (x − r)/d,
//! ```
//!
//! σ_a² being the prior's radial variance combined with the range's information a(d). Far
//! from the target (σ_a ≪ d) this is the paper's R; within a few σ it keeps the bearing from
//! claiming a precision that only holds at the linearisation's distance. The steps stop once the position moves less
//! than [`UPDATE_STEP_TOL`], after at most [`UPDATE_ITERATIONS`]. The covariance is then
//! Joseph's form at the last linearisation,
//!
//! ```text
//! P⁺ = (I − K H) P (I − K H)ᵀ + K R Kᵀ,
//! ```
//!
//! which stays symmetric positive semi-definite under rounding; the result is symmetrised.
//! No measurement means a prediction-only step.
//!
//! Measured (20 seeds each, from tick 20): on fig3 (paper formulation) the mean squared error
//! over the trace goes from 5.3 to 0.58 and the share beyond the 99 % bound from 22 % to
//! 0.02 %; the test
//! `update_is_consistent_a_few_centimetres_from_the_target` replays the failing geometry.

use nalgebra::{Matrix2, Matrix4, Matrix4x2, Vector2, Vector4};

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
        let (mut mean, mut cov) = (self.mean, self.cov);
        if motion == MotionModel::ConstantVelocity {
            // F = [[I, Δt·I], [0, I]] applied in place: rows (F P), then columns ((F P) Fᵀ).
            for k in 0..2 {
                let v = mean[k + 2];
                mean[k] += elapsed * v;
                for c in 0..4 {
                    let below = cov[(k + 2, c)];
                    cov[(k, c)] += elapsed * below;
                }
                for r in 0..4 {
                    let right = cov[(r, k + 2)];
                    cov[(r, k)] += elapsed * right;
                }
            }
        }
        let noise = q * elapsed / period;
        for i in 0..4 {
            cov[(i, i)] += noise;
        }
        Self {
            mean,
            cov: cov.symmetric_part(),
        }
    }

    /// Applies one range–bearing measurement from a robot at `robot`, by the iterated update
    /// of the module docs. Returns `false` (and leaves the estimate unchanged) if an
    /// innovation covariance is singular or the result would not be finite.
    pub fn update(
        &mut self,
        sensor: &SensorModel<F>,
        robot: &Vector2<F>,
        range: F,
        bearing: F,
    ) -> bool {
        self.update_iterated(sensor, robot, range, bearing, UPDATE_ITERATIONS)
    }

    /// [`TargetFilter::update`] with at most `iterations` Gauss–Newton steps (1: the EKF).
    fn update_iterated(
        &mut self,
        sensor: &SensorModel<F>,
        robot: &Vector2<F>,
        range: F,
        bearing: F,
        iterations: usize,
    ) -> bool {
        let tol2 = F::lit(UPDATE_STEP_TOL * UPDATE_STEP_TOL);
        let mut x = self.mean;
        let mut last = None;
        for _ in 0..iterations {
            let Some(step) = self.linearised_at(sensor, robot, range, bearing, &x) else {
                return false;
            };
            let (dx, dy) = (step.mean[0] - x[0], step.mean[1] - x[1]);
            let moved = dx * dx + dy * dy;
            x = step.mean;
            last = Some(step);
            if !(moved > tol2) {
                break;
            }
        }
        let Some(step) = last else {
            return false;
        };
        let cov = self.joseph(&step);
        if !(x.iter().all(|v| v.finite()) && cov.iter().all(|v| v.finite())) {
            return false;
        }
        self.mean = x;
        self.cov = cov.symmetric_part();
        true
    }

    /// One Gauss–Newton step of the update, linearised at `x`: the Jacobian H and the noise
    /// R at x's position, and the new mean `x̂ + K (z − h(x) − H (x̂ − x))`.
    ///
    /// H = [H₂ 0] (the measurement sees the position only) and R is diagonal, so the products
    /// are written on H₂ and R's diagonal: each sum is nalgebra's dense one, in its order
    /// (k ascending), without the terms that are exactly zero, so the values are the dense
    /// products' (a zero's sign aside); about 40 % of the multiplies and of the update's code
    /// on the MCU are gone (docs/PERFORMANCE.md, "The zone belief (issue #13)"). The test
    /// `the_structured_update_is_the_dense_one` holds it to the dense formulas.
    fn linearised_at(
        &self,
        sensor: &SensorModel<F>,
        robot: &Vector2<F>,
        range: F,
        bearing: F,
        x: &Vector4<F>,
    ) -> Option<LinearisedStep<F>> {
        let target = Vector2::new(x[0], x[1]);
        let p = robot - target;
        let (hr, hb) = jacobian(&p);
        let h = Matrix2::new(hr.x, hr.y, hb.x, hb.y);
        let d = (p.norm_squared() + F::lit(GEOMETRY_EPS)).root();
        let (a, b) = information(sensor, d);
        // The radial variance of the target about the robot, the range's information
        // included: σ_a² = (1/(nᵀPn) + a)⁻¹, n = (x − r)/d.
        let radial_prior = hr.dot(&(self.position_cov() * hr));
        let radial = radial_prior / (F::one() + a * radial_prior);
        let r = Vector2::new(F::one() / a, (F::one() + radial / (d * d)) / b);
        let zhat = predict(robot, &target);
        let innovation = Vector2::new(range - zhat.x, wrap_angle(bearing - zhat.y));
        // P Hᵀ = P's first two columns times H₂ᵀ; H P Hᵀ + R.
        let pc = &self.cov;
        let pht = Matrix4x2::from_fn(|i, j| pc[(i, 0)] * h[(j, 0)] + pc[(i, 1)] * h[(j, 1)]);
        let mut s = Matrix2::from_fn(|i, j| h[(i, 0)] * pht[(0, j)] + h[(i, 1)] * pht[(1, j)]);
        s[(0, 0)] += r.x;
        s[(1, 1)] += r.y;
        let s_inv = inverse2(&s)?;
        let gain = pht * s_inv;
        let dx = x - self.mean;
        let h_dx = Vector2::new(
            h[(0, 0)] * dx[0] + h[(0, 1)] * dx[1],
            h[(1, 0)] * dx[0] + h[(1, 1)] * dx[1],
        );
        let mean = self.mean + gain * (innovation + h_dx);
        mean.iter()
            .all(|v| v.finite())
            .then_some(LinearisedStep { mean, gain, h, r })
    }

    /// The Joseph form `(I − KH) P (I − KH)ᵀ + K R Kᵀ` of `step` on this covariance, with
    /// H = [H₂ 0] and R diagonal ([`Self::linearised_at`]): `I − KH` is `A = I₄ₓ₂ − K H₂` in
    /// its first two columns and e₂, e₃ in its last two.
    fn joseph(&self, step: &LinearisedStep<F>) -> Matrix4<F> {
        let (k, p) = (&step.gain, &self.cov);
        let kh = k * step.h;
        let a = Matrix4x2::from_fn(|i, j| {
            let id = if i == j { F::one() } else { F::zero() };
            id - kh[(i, j)]
        });
        // T = (I − KH) P, then T (I − KH)ᵀ.
        let t = Matrix4::from_fn(|i, j| {
            let v = a[(i, 0)] * p[(0, j)] + a[(i, 1)] * p[(1, j)];
            if i >= 2 {
                v + p[(i, j)]
            } else {
                v
            }
        });
        let kr = Matrix4x2::from_fn(|i, j| k[(i, j)] * step.r[j]);
        Matrix4::from_fn(|i, j| {
            let v = t[(i, 0)] * a[(j, 0)] + t[(i, 1)] * a[(j, 1)];
            let v = if j >= 2 { v + t[(i, j)] } else { v };
            v + (kr[(i, 0)] * k[(j, 0)] + kr[(i, 1)] * k[(j, 1)])
        })
    }
}

/// The most Gauss–Newton steps of one update (the iterated EKF; module docs).
pub const UPDATE_ITERATIONS: usize = 8;
/// The steps stop once the position estimate moves less than this (m).
pub const UPDATE_STEP_TOL: f64 = 1e-4;

/// One linearisation of the update: the mean it gives, and the gain, Jacobian and noise
/// the covariance update uses.
struct LinearisedStep<F: Real> {
    mean: Vector4<F>,
    gain: Matrix4x2<F>,
    /// H's position block H₂ (rows: range, bearing); H = [H₂ 0].
    h: Matrix2<F>,
    /// R's diagonal (range, bearing); R is diagonal.
    r: Vector2<F>,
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

    /// The structured products of `linearised_at` and `joseph` against the dense formulas
    /// they replace (H as a 2×4 matrix, R as a 2×2 one), on random filters and measurements:
    /// equal value for value, in f64 and in f32.
    #[test]
    fn the_structured_update_is_the_dense_one() {
        fn check<F: Real>(rng: &mut ChaCha8Rng) {
            let mut u = |lo: f64, hi: f64| F::lit(rng.random_range(lo..hi));
            let l = Matrix4::from_fn(|i, j| if j <= i { u(-1.0, 1.0) } else { F::zero() });
            let cov = l * l.transpose() + Matrix4::identity() * u(0.01, 0.1);
            let f = TargetFilter {
                mean: Vector4::from_fn(|_, _| u(-3.0, 3.0)),
                cov,
            };
            let robot = Vector2::new(u(-3.0, 3.0), u(-3.0, 3.0));
            let x = f.mean + Vector4::from_fn(|_, _| u(-0.2, 0.2));
            let (range, bearing) = (u(0.1, 5.0), u(-3.0, 3.0));
            let sensor = SensorModel::<F>::default();
            let step = f
                .linearised_at(&sensor, &robot, range, bearing, &x)
                .unwrap();
            // The dense forms.
            let (hr, hb) = jacobian(&(robot - Vector2::new(x[0], x[1])));
            let mut h = nalgebra::Matrix2x4::zeros();
            h[(0, 0)] = hr.x;
            h[(0, 1)] = hr.y;
            h[(1, 0)] = hb.x;
            h[(1, 1)] = hb.y;
            let r = Matrix2::new(step.r.x, F::zero(), F::zero(), step.r.y);
            let pht: Matrix4x2<F> = f.cov * h.transpose();
            let gain = pht * inverse2(&(h * pht + r)).unwrap();
            assert_eq!(gain, step.gain);
            let zhat = predict(&robot, &Vector2::new(x[0], x[1]));
            let innovation = Vector2::new(range - zhat.x, wrap_angle(bearing - zhat.y));
            assert_eq!(f.mean + gain * (innovation + h * (x - f.mean)), step.mean);
            let ikh = Matrix4::identity() - gain * h;
            let dense = ikh * f.cov * ikh.transpose() + gain * r * gain.transpose();
            assert_eq!(dense, f.joseph(&step));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for _ in 0..2000 {
            check::<f64>(&mut rng);
            check::<f32>(&mut rng);
        }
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

    /// Squared Mahalanobis distance of the position estimate from the truth.
    fn position_nees(f: &TargetFilter<f64>, truth: &Vector2<f64>) -> f64 {
        let e = f.position() - truth;
        let info = f.position_cov().try_inverse().expect("SPD");
        (e.transpose() * info * e)[0]
    }

    /// Monte Carlo of `updates` updates in a row from one robot at `distance` (m, uniform)
    /// from the true target, the prior consistent (σ uniform in `sigma`, the mean drawn from
    /// it), the range clamped at 0 as the world draws it: (share of draws beyond χ²₂'s 99 %
    /// point, mean position NEES / 2).
    fn nees_after_updates(
        distance: core::ops::Range<f64>,
        sigma: core::ops::Range<f64>,
        updates: usize,
        iterations: usize,
    ) -> (f64, f64) {
        let s = sensor();
        let normal = Normal::new(0.0, 1.0).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let (mut beyond, mut sum, n) = (0usize, 0.0, 4000usize);
        for _ in 0..n {
            let truth = Vector2::new(1.0, -2.0);
            let sd: f64 = rng.random_range(sigma.clone());
            let angle: f64 = rng.random_range(0.0..core::f64::consts::TAU);
            let robot =
                truth + Vector2::new(angle.cos(), angle.sin()) * rng.random_range(distance.clone());
            let mut cov = Matrix4::identity() * 0.01;
            cov[(0, 0)] = sd * sd;
            cov[(1, 1)] = sd * sd;
            let offset = Vector2::new(normal.sample(&mut rng), normal.sample(&mut rng)) * sd;
            let mut f = TargetFilter {
                mean: Vector4::new(truth.x + offset.x, truth.y + offset.y, 0.0, 0.0),
                cov,
            };
            for _ in 0..updates {
                let z = predict(&robot, &truth);
                let d = ((robot - truth).norm_squared() + GEOMETRY_EPS).sqrt();
                let (a, b) = information(&s, d);
                let range = (z.x + normal.sample(&mut rng) / a.sqrt()).max(0.0);
                let bearing = z.y + normal.sample(&mut rng) / b.sqrt();
                assert!(f.update_iterated(&s, &robot, range, bearing, iterations));
            }
            let e = position_nees(&f, &truth);
            sum += e;
            beyond += usize::from(e > 9.21);
        }
        (beyond as f64 / n as f64, sum / n as f64 / 2.0)
    }

    /// The geometry that broke the one-shot EKF (issue #12, fig3 seed 3): a robot 2–5 cm from
    /// the true target with a prior of σ 0.1–0.2 m, so the estimate is typically 10–30 cm away
    /// and the predicted bearing can be off by up to π; five updates from there. The one-shot
    /// EKF ends with 56 % of the draws beyond the 99 % bound and a mean NEES 10.7× its
    /// expectation; the iterated update with 10 % and 1.6× (a static robot's five updates
    /// share one geometry, where the posterior is a non-Gaussian wedge; in closed loop, where
    /// the robots move, 0.02 % of target-ticks are beyond: docs/EXPERIMENTS.md). A robot 1–3 m away
    /// sees both consistent.
    #[test]
    fn update_is_consistent_a_few_centimetres_from_the_target() {
        let (beyond_ekf, ratio_ekf) = nees_after_updates(0.02..0.05, 0.1..0.2, 5, 1);
        assert!(
            beyond_ekf > 0.5 && ratio_ekf > 10.0,
            "the one-shot EKF is inconsistent here: {beyond_ekf} beyond, NEES/2 {ratio_ekf}"
        );
        let (beyond, ratio) = nees_after_updates(0.02..0.05, 0.1..0.2, 5, UPDATE_ITERATIONS);
        assert!(
            beyond < 0.15 && (0.5..=2.0).contains(&ratio),
            "iterated, a few cm away: {beyond} beyond the 99 % bound, NEES/2 {ratio}"
        );
        for iterations in [1, UPDATE_ITERATIONS] {
            let (beyond, ratio) = nees_after_updates(1.0..3.0, 0.1..0.5, 5, iterations);
            assert!(
                beyond <= 0.02 && (0.5..=2.0).contains(&ratio),
                "{iterations} iterations, 1–3 m away: {beyond} beyond, NEES/2 {ratio}"
            );
        }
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
