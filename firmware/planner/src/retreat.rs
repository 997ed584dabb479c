//! A robot's own failsafe: what it does on a tick without a valid command, from what it knows
//! on board (the Config's zone means and covariances and its own limits, all carried by the
//! wire Config). The simulated robots run this code, and so can a robot's board.
//!
//! # The retreat law
//! A robot at x without a command for k ≥ [`crate::model::Failsafe::after_ticks`] ticks in a row under
//! [`crate::model::FailsafeMode::Retreat`] moves away from the zones whose reach it is in. Zone j, with mean
//! μ_j, covariance Σ_j and σ_j = √λ_max(Σ_j), reaches
//!
//! ```text
//! ρ_j = r_j + κ·σ_j          sensing zone (eq. 10): its disc, widened by κσ
//! ρ_j = δ_j·R + κ·σ_j        jammer (eq. 3, 6): a/c* < δ₂ needs a < δ₂·c* ≤ δ₂·R,
//!                             with R = comm_range, the largest c* can be
//! ```
//!
//! with κ = [`KAPPA`]. Inside a reach the robot is pushed away from the mean, the harder the
//! nearer it is, and the pushes of all the zones add:
//!
//! ```text
//! p = Σ_j w_j·(x − μ_j)/‖x − μ_j‖,   w_j = max(0, 1 − ‖x − μ_j‖/ρ_j)
//! u = s·p/‖p‖  if ‖p‖ > 0, else 0 (hold)
//! ```
//!
//! where s is the speed bound (v_max of the norm bound; u_max of the paper's box, whose disc of
//! radius u_max lies inside the box). With a workspace, u is cut per axis so that x + dt·u
//! stays inside it. The robot then applies u as it applies any command
//! ([`within_limits`]: the speed bound, then the acceleration bound from its current
//! velocity), so it never moves faster, or turns harder, than its limits allow. Outside every
//! reach p = 0 and it holds (braking within its acceleration bound). A robot exactly at a
//! mean is pushed along +x (a fixed choice: the law must not depend on anything it does not
//! know).
//!
//! Why it frees a jammed robot: jamming needs a < δ₂·c* (eq. 3), and moving away from the
//! jammer's mean raises a, whatever the teammates do; the paper's robot, which stops, keeps
//! its a while its teammates' moves raise its c* (issue #13, "the trap").

use nalgebra::Vector2;

use crate::model::{Config, RobotLimits, SpeedLimit};
use crate::Real;

/// κ: a zone's reach is widened by κσ of its mean's uncertainty (3σ holds 98.9 % of a 2-D
/// Gaussian's mass).
pub const KAPPA: f64 = 3.0;

/// √λ_max of a symmetric 2×2 covariance [[a, b], [b, c]]: λ_max = (a + c)/2 + √(((a − c)/2)² +
/// b²).
fn sigma_max<F: Real>(a: F, b: F, c: F) -> F {
    let half = F::lit(0.5);
    let m = (a + c) * half;
    let d = (a - c) * half;
    (m + (d * d + b * b).root()).fmax(F::zero()).root()
}

/// The push of one zone on a robot at `x`: w·(x − μ)/‖x − μ‖ (module docs), zero outside the
/// reach ρ.
fn push<F: Real>(x: &Vector2<F>, mean: &Vector2<F>, reach: F) -> Vector2<F> {
    let away = x - mean;
    let d = away.norm();
    if !(d < reach) {
        return Vector2::zeros();
    }
    let w = F::one() - d / reach;
    if d > F::zero() {
        away * (w / d)
    } else {
        Vector2::new(w, F::zero())
    }
}

/// The retreat command (m/s) of a robot at `x` (module docs), before its limits are applied:
/// zero (hold) outside every zone's reach.
pub fn retreat_velocity<F: Real>(config: &Config<F>, x: &Vector2<F>) -> Vector2<F> {
    let kappa = F::lit(KAPPA);
    let mut p = Vector2::zeros();
    for z in config.sensing_zones.iter() {
        let s = sigma_max(z.cov[(0, 0)], z.cov[(0, 1)], z.cov[(1, 1)]);
        p += push(x, &z.mean, z.radius + kappa * s);
    }
    for z in config.comm_zones.iter() {
        let s = sigma_max(z.cov[(0, 0)], z.cov[(0, 1)], z.cov[(1, 1)]);
        p += push(x, &z.mean, z.delta * config.comm_range + kappa * s);
    }
    let n = p.norm();
    if !(n > F::lit(1e-9)) {
        return Vector2::zeros();
    }
    let mut u = p * (config.limits.speed.per_axis() / n);
    if let Some(ws) = &config.workspace {
        let dt = config.dt;
        for k in 0..2 {
            let next = (x[k] + dt * u[k]).fmax(ws.min[k]).fmin(ws.max[k]);
            u[k] = (next - x[k]) / dt;
        }
    }
    u
}

/// A command `u` as a robot with `limits` applies it, moving at `v` now: clamped to the speed
/// bound (per axis for the paper's box, scaled onto the disc for a norm bound), then, with an
/// acceleration bound, moved toward v until ‖u − v‖ ≤ a_max·dt (on the segment from v, so it
/// stays within the speed bound when v is).
pub fn within_limits<F: Real>(
    u: Vector2<F>,
    v: Vector2<F>,
    limits: &RobotLimits<F>,
    dt: F,
) -> Vector2<F> {
    let mut u = match limits.speed {
        SpeedLimit::Box(m) => u.map(|c| c.fmax(-m).fmin(m)),
        SpeedLimit::Norm(m) if u.norm() > m => u * (m / u.norm()),
        SpeedLimit::Norm(_) => u,
    };
    if let Some(a) = limits.accel {
        let step = u - v;
        let max = a * dt;
        if step.norm() > max {
            u = v + step * (max / step.norm());
        }
    }
    u
}

/// The velocity a robot applies on a tick without a valid command, its `ticks`-th in a row
/// (≥ 1), at `x` moving at `v`: the retreat ([`retreat_velocity`] within its limits) when its
/// failsafe says so ([`crate::model::Failsafe::retreats`]), else it stops (0).
pub fn failsafe_velocity<F: Real>(
    config: &Config<F>,
    x: &Vector2<F>,
    v: &Vector2<F>,
    ticks: u32,
) -> Vector2<F> {
    if !config.limits.failsafe.retreats(ticks) {
        return Vector2::zeros();
    }
    within_limits(retreat_velocity(config, x), *v, &config.limits, config.dt)
}

#[cfg(test)]
#[allow(clippy::float_cmp, reason = "zeros and clamps are exact")]
mod tests {
    use super::*;
    use crate::model::{CommZone, FailsafeMode, SensingZone, Workspace};
    use nalgebra::Matrix2;

    fn config() -> Config<f64> {
        let mut c = Config::new(2, 0.1, 1.0);
        c.limits = RobotLimits::flyable();
        c.comm_range = 8.0;
        c.comm_zones
            .push(CommZone {
                mean: Vector2::zeros(),
                cov: Matrix2::identity() * 0.04,
                delta: 0.4,
                eps: 0.99,
            })
            .unwrap();
        c
    }

    #[test]
    fn a_robot_in_a_jammers_reach_moves_straight_away_at_full_speed() {
        let c = config();
        // Reach 0.4·8 + 3·0.2 = 3.8 m.
        let u = retreat_velocity(&c, &Vector2::new(1.0, 1.0));
        assert!((u.norm() - 1.0).abs() < 1e-12);
        assert!((u.x - u.y).abs() < 1e-12 && u.x > 0.0);
        assert_eq!(
            retreat_velocity(&c, &Vector2::new(3.9, 0.0)),
            Vector2::zeros()
        );
        assert!(retreat_velocity(&c, &Vector2::new(3.7, 0.0)).x > 0.99);
        // At the mean itself: +x.
        assert_eq!(
            retreat_velocity(&c, &Vector2::zeros()),
            Vector2::new(1.0, 0.0)
        );
    }

    #[test]
    fn pushes_add_and_balanced_pushes_hold() {
        let mut c = config();
        c.sensing_zones
            .push(SensingZone {
                mean: Vector2::new(2.0, 0.0),
                cov: Matrix2::identity() * 0.04,
                radius: 1.0,
                eps: 0.05,
            })
            .unwrap();
        // Between the jammer (push +x, w = 1 − 1.7/3.8) and the sensing zone (push −x,
        // w = 1 − 0.3/1.6): the nearer pushes harder; at 1.2 m the jammer still wins.
        let u = retreat_velocity(&c, &Vector2::new(1.7, 0.0));
        assert!(
            u.x < 0.0,
            "the sensing zone 0.3 m away pushes harder: {u:?}"
        );
        assert!(retreat_velocity(&c, &Vector2::new(1.2, 0.0)).x > 0.0);
        // A second jammer symmetric about the robot cancels the first: hold.
        let mut c = config();
        let z = c.comm_zones[0];
        c.comm_zones
            .push(CommZone {
                mean: Vector2::new(2.0, 0.0),
                ..z
            })
            .unwrap();
        assert_eq!(
            retreat_velocity(&c, &Vector2::new(1.0, 0.0)),
            Vector2::zeros()
        );
    }

    #[test]
    fn the_workspace_and_the_limits_hold_the_retreat() {
        let mut c = config();
        c.workspace = Some(Workspace {
            min: Vector2::new(-5.0, -5.0),
            max: Vector2::new(1.05, 5.0),
        });
        let x = Vector2::new(1.0, 0.0);
        let u = retreat_velocity(&c, &x);
        assert!((x.x + c.dt * u.x - 1.05).abs() < 1e-12, "{u:?}");
        // From rest, a_max·dt = 0.2 m/s of speed this tick.
        let v = failsafe_velocity(&c, &Vector2::new(-1.0, 0.0), &Vector2::zeros(), 1);
        assert!((v.norm() - 0.2).abs() < 1e-12 && v.x < 0.0, "{v:?}");
        // The paper's box: within it.
        let mut c = config();
        c.limits = RobotLimits::paper(1.0);
        c.limits.failsafe.mode = FailsafeMode::Retreat;
        let v = failsafe_velocity(&c, &Vector2::new(1.0, 2.0), &Vector2::zeros(), 1);
        assert!(v.x.abs() <= 1.0 && v.y.abs() <= 1.0 && (v.norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn hold_and_the_first_ticks_before_after_ticks_stop() {
        let mut c = config();
        c.limits.failsafe.after_ticks = 3;
        let (x, v) = (Vector2::new(1.0, 0.0), Vector2::new(0.0, 0.5));
        assert_eq!(failsafe_velocity(&c, &x, &v, 1), Vector2::zeros());
        assert_eq!(failsafe_velocity(&c, &x, &v, 2), Vector2::zeros());
        assert!(failsafe_velocity(&c, &x, &v, 3).x > 0.0);
        c.limits.failsafe.mode = FailsafeMode::Hold;
        assert_eq!(failsafe_velocity(&c, &x, &v, 30), Vector2::zeros());
    }

    #[test]
    fn the_f32_law_is_the_f64_law() {
        let c = config();
        let c32 = c.cast::<f32>();
        for &(x, y) in &[(0.3f32, -2.0f32), (-3.0, 1.0), (2.5, 2.5), (0.0, 0.0)] {
            let u = retreat_velocity(&c, &Vector2::new(f64::from(x), f64::from(y)));
            let u32 = retreat_velocity(&c32, &Vector2::new(x, y));
            assert!((u.x - f64::from(u32.x)).abs() < 1e-6);
            assert!((u.y - f64::from(u32.y)).abs() < 1e-6);
        }
    }
}
