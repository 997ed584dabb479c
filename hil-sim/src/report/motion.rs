//! Motion quality (issue #12): how the robots move, against the limits a real robot has.
//!
//! Computed from the run's log alone ([`RobotRecord::applied`], the velocity each robot applied
//! in each tick after the failsafe and the world's clamp, and the true positions), so it
//! measures what the robots did, whatever the planner meant. The limits it compares against,
//! [`MotionLimits`], come from the scenario through [`MotionLimits::of`] only.
//!
//! Conventions shared by every figure:
//! - a *robot-tick* is one robot in one tick of the log; u_t is its applied velocity in tick t
//!   (m/s), so its position moves by u_t·dt;
//! - robots start at rest: u₋₁ = 0, so tick 0 has an acceleration too;
//! - a robot *moves* in a tick when ‖u_t‖ > [`REST_MPS`], and is *at rest* otherwise;
//! - the acceleration of a robot-tick is a_t = ‖u_t − u_{t−1}‖ / dt (m/s²);
//! - *the planner's command was applied* in a robot-tick when the tick got a TickOutput
//!   ([`Answer::Planned`], whatever its status: the failsafe applies every TickOutput, see
//!   `session::failsafe`) and the robot was not jammed (a jammed robot loses its command and
//!   stops). Otherwise the robot was stopped by the failsafe (u_t = 0);
//! - a share is a fraction in [0, 1]; a figure with nothing to count is NaN (`null` in JSON),
//!   and a figure about a limit the scenario does not set is `None` (`null`).

use serde::Serialize;

use crate::report::count_u32;
use crate::scenario::Scenario;
use crate::session::{Answer, RobotRecord, RunLog, TickRecord};
use crate::stats::Quantiles;

/// A speed at or below this is at rest (m/s); above it the robot moves.
pub const REST_MPS: f64 = 1e-3;

/// A robot-tick is *at* a limit when it is within this fraction of it (or beyond).
pub const AT_LIMIT: f64 = 0.01;

/// The relative tolerance of [`MotionSummary::accel_within_limit_share`]: a_t ≤ a_max·(1 + 1e-6).
///
/// It absorbs the round-off of forming a_t from the logged velocities, nothing more. In
/// particular it does not absorb the wire's quantisation of a command to whole mm/s (rounded
/// toward zero per axis, `protocol::units::mm_s_from_mps`), which can move ‖Δu‖ by up to
/// √2 mm/s (1.4 % of a_max·dt at a_max = 1 m/s², dt = 0.1 s): a planner that holds its
/// acceleration bound on the float command with no margin can be measured just over the limit.
pub const ACCEL_TOLERANCE: f64 = 1e-6;

/// The speed bound of a robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", content = "max_mps", rename_all = "snake_case")]
pub enum SpeedBound {
    /// The paper's per-axis box: |u_x|, |u_y| ≤ u_max (m/s).
    Box(f64),
    /// A norm bound: ‖u‖ ≤ v_max (m/s).
    Norm(f64),
}

impl SpeedBound {
    /// The robot-tick's velocity is at the bound: within [`AT_LIMIT`] of it, or beyond. For the
    /// box, either axis: max(|u_x|, |u_y|) ≥ 0.99·u_max; for the norm, ‖u‖ ≥ 0.99·v_max.
    pub fn at_limit(&self, u: [f64; 2]) -> bool {
        match *self {
            SpeedBound::Box(max) => u[0].abs().max(u[1].abs()) >= (1.0 - AT_LIMIT) * max,
            SpeedBound::Norm(max) => norm(u) >= (1.0 - AT_LIMIT) * max,
        }
    }
}

/// A robot's motion limits, as the mission declares them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MotionLimits {
    /// The speed bound.
    pub speed: SpeedBound,
    /// a_max (m/s²): ‖u_t − u_{t−1}‖ ≤ a_max·dt; `None` without an acceleration bound.
    pub accel: Option<f64>,
    /// d_s (m): the least distance a robot keeps from every target; `None` without a
    /// standoff.
    pub standoff: Option<f64>,
}

impl MotionLimits {
    /// The limits of a scenario's robots. The one place that reads them from the scenario.
    ///
    /// Today the mission has only the paper's formulation: the per-axis box of `u_max`, no
    /// acceleration bound, no standoff.
    pub fn of(s: &Scenario) -> MotionLimits {
        let l = s.mission.limits();
        MotionLimits {
            speed: match l.speed {
                planner::model::SpeedLimit::Box(u) => SpeedBound::Box(u),
                planner::model::SpeedLimit::Norm(v) => SpeedBound::Norm(v),
            },
            accel: l.accel,
            standoff: l.standoff.map(|s| s.distance),
        }
    }
}

/// summary.json `motion`: how the robots moved (module docs for the conventions).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MotionSummary {
    /// The limits the figures are measured against ([`MotionLimits::of`] the scenario).
    pub limits: MotionLimits,
    /// Robot-ticks counted: robots × ticks.
    pub robot_ticks: u32,
    /// Moving pairs: robot-ticks t ≥ 1 with ‖u_t‖ > 1e-3 and ‖u_{t−1}‖ > 1e-3 m/s.
    pub moving_pairs: u32,
    /// Among the moving pairs, the share whose direction turns by more than 90°: the angle
    /// between u_{t−1} and u_t exceeds 90°, i.e. u_{t−1}·u_t < 0 (a turn of exactly 90° does
    /// not count).
    pub turns_over_90_share: f64,
    /// The mean angle between u_{t−1} and u_t over the moving pairs (degrees, 0 to 180).
    pub mean_turn_deg: f64,
    /// The largest acceleration a_t = ‖u_t − u_{t−1}‖/dt over every robot-tick (m/s²).
    pub accel_peak_mps2: f64,
    /// The 99th percentile (nearest rank) of a_t over every robot-tick (m/s²).
    pub accel_p99_mps2: f64,
    /// Robot-ticks where the planner's command was applied (module docs). Their a_t is taken
    /// against the velocity the robot actually had, as the acceleration bound is: u₋₁ = 0 at
    /// the start, and u_{t−1} = 0 after a failsafe stop (the robot's u_prev is then zero, not
    /// the last command), so tick 0 and the tick that resumes after a stop count. The stop
    /// itself is not the planner's command and does not.
    pub planned_robot_ticks: u32,
    /// The largest a_t over those robot-ticks (m/s²).
    pub accel_planned_peak_mps2: f64,
    /// The 99th percentile of a_t over those robot-ticks (m/s²).
    pub accel_planned_p99_mps2: f64,
    /// Over those robot-ticks, the share with a_t ≤ a_max·(1 + [`ACCEL_TOLERANCE`]) (the
    /// relative 1e-6 absorbs round-off only; see its docs for the wire's quantisation).
    /// `None` without an acceleration bound.
    pub accel_within_limit_share: Option<f64>,
    /// The least distance from any robot to any true target over the run (m), positions at the
    /// start of each tick (`ticks.csv`'s x, y and `targets.csv`'s x_true, y_true). NaN without
    /// targets.
    pub min_target_distance_m: f64,
    /// The share of robot-ticks whose distance to every true target is ≥ d_s. `None` without a
    /// standoff.
    pub share_beyond_standoff: Option<f64>,
    /// The share of robot-ticks with some true target closer than d_s/2. `None` without a
    /// standoff.
    pub share_below_half_standoff: Option<f64>,
    /// Per robot, the length of its path: Σ_t ‖u_t‖·dt over every tick, the last tick's move
    /// included (m).
    pub path_length_m: Vec<f64>,
    /// The mean of `path_length_m` over the robots (m).
    pub path_length_mean_m: f64,
    /// The share of robot-ticks at the speed bound ([`SpeedBound::at_limit`]: within 1 % of it
    /// or beyond; for the box, either axis at u_max).
    pub share_at_speed_limit: f64,
    /// The share of robot-ticks with a_t ≥ 0.99·a_max (at the bound or beyond, every robot-tick
    /// counted, failsafe stops too). `None` without an acceleration bound.
    pub share_at_accel_limit: Option<f64>,
    /// The share of robot-ticks at rest: ‖u_t‖ ≤ 1e-3 m/s.
    pub share_at_rest: f64,
}

fn norm(u: [f64; 2]) -> f64 {
    u[0].hypot(u[1])
}

fn share(n: usize, of: usize) -> f64 {
    if of == 0 {
        f64::NAN
    } else {
        n as f64 / of as f64
    }
}

/// The planner's command was applied to robot `r` in tick `t` (module docs).
pub fn planner_applied(t: &TickRecord, r: &RobotRecord) -> bool {
    matches!(t.answer, Answer::Planned(_)) && !r.jammed
}

impl MotionSummary {
    /// The motion figures of a run.
    pub fn of(log: &RunLog, limits: &MotionLimits) -> MotionSummary {
        Self::of_ticks(&log.ticks, log.dt, limits)
    }

    /// The motion figures of the ticks of a run of period `dt` (s).
    pub fn of_ticks(ticks: &[TickRecord], dt: f64, limits: &MotionLimits) -> MotionSummary {
        let mut acc = MotionAcc::new(dt, limits);
        ticks.iter().for_each(|t| acc.push(t));
        acc.finish()
    }
}

/// One robot's running state in a [`MotionAcc`].
#[derive(Debug, Clone, Default)]
struct RobotMotion {
    /// u_{t−1}; `None` before the first tick.
    prev: Option<[f64; 2]>,
    length: f64,
    turn_sum: f64,
}

/// [`MotionSummary`] computed tick by tick, in bounded memory: the accelerations' percentiles
/// come from [`Quantiles`] (exact up to 8192 robot-ticks, within 0.1 % above beyond).
#[derive(Debug, Clone)]
pub struct MotionAcc {
    dt: f64,
    limits: MotionLimits,
    robots: Vec<RobotMotion>,
    accel: Quantiles,
    accel_planned: Quantiles,
    within: usize,
    moving_pairs: usize,
    turns_over_90: usize,
    at_speed: usize,
    at_accel: usize,
    at_rest: usize,
    beyond: usize,
    below_half: usize,
    min_target_distance: f64,
}

impl MotionAcc {
    /// Nothing seen yet, for a run of period `dt` (s) against `limits`.
    pub fn new(dt: f64, limits: &MotionLimits) -> MotionAcc {
        MotionAcc {
            dt,
            limits: *limits,
            robots: Vec::new(),
            accel: Quantiles::new(),
            accel_planned: Quantiles::new(),
            within: 0,
            moving_pairs: 0,
            turns_over_90: 0,
            at_speed: 0,
            at_accel: 0,
            at_rest: 0,
            beyond: 0,
            below_half: 0,
            min_target_distance: f64::INFINITY,
        }
    }

    /// Adds a tick. The robots are those of the first tick.
    pub fn push(&mut self, t: &TickRecord) {
        if self.accel.count() == 0 && self.robots.is_empty() {
            self.robots = vec![RobotMotion::default(); t.robots.len()];
        }
        let (dt, limits) = (self.dt, self.limits);
        for (state, r) in self.robots.iter_mut().zip(&t.robots) {
            let u = r.applied;
            let u_prev = state.prev.unwrap_or([0.0; 2]);
            let a = norm([u[0] - u_prev[0], u[1] - u_prev[1]]) / dt;
            self.accel.push(a);
            if planner_applied(t, r) {
                self.accel_planned.push(a);
                if let Some(a_max) = limits.accel {
                    self.within += usize::from(a <= a_max * (1.0 + ACCEL_TOLERANCE));
                }
            }
            if state.prev.is_some() && norm(u) > REST_MPS && norm(u_prev) > REST_MPS {
                self.moving_pairs += 1;
                let dot = u[0] * u_prev[0] + u[1] * u_prev[1];
                let cross = u_prev[0] * u[1] - u_prev[1] * u[0];
                state.turn_sum += cross.abs().atan2(dot).to_degrees();
                self.turns_over_90 += usize::from(dot < 0.0);
            }
            state.length += norm(u) * dt;
            self.at_speed += usize::from(limits.speed.at_limit(u));
            self.at_rest += usize::from(norm(u) <= REST_MPS);
            if let Some(a_max) = limits.accel {
                self.at_accel += usize::from(a >= (1.0 - AT_LIMIT) * a_max);
            }
            let nearest = t
                .targets
                .iter()
                .map(|g| (g.truth - r.position).norm())
                .fold(f64::INFINITY, f64::min);
            self.min_target_distance = self.min_target_distance.min(nearest);
            if let Some(d) = limits.standoff {
                self.beyond += usize::from(nearest >= d);
                self.below_half += usize::from(nearest < d / 2.0);
            }
            state.prev = Some(u);
        }
    }

    /// The figures of the ticks pushed so far.
    #[allow(
        clippy::cast_possible_truncation,
        reason = "robot-ticks of one run fit a usize"
    )]
    pub fn finish(&mut self) -> MotionSummary {
        let limits = &self.limits;
        let robot_ticks = self.accel.count() as usize;
        let planned = self.accel_planned.count() as usize;
        let n_robots = self.robots.len();
        let within = limits.accel.map(|_| share(self.within, planned));
        let peak = |q: &Quantiles| {
            if q.count() == 0 {
                f64::NAN
            } else {
                q.max().max(0.0)
            }
        };
        let path_length_m: Vec<f64> = self.robots.iter().map(|r| r.length).collect();
        let turn_sum: f64 = self.robots.iter().map(|r| r.turn_sum).sum();
        let path_length_mean_m = share(1, n_robots) * path_length_m.iter().sum::<f64>();
        MotionSummary {
            limits: *limits,
            robot_ticks: count_u32(robot_ticks),
            moving_pairs: count_u32(self.moving_pairs),
            turns_over_90_share: share(self.turns_over_90, self.moving_pairs),
            mean_turn_deg: turn_sum * share(1, self.moving_pairs),
            accel_peak_mps2: peak(&self.accel),
            accel_p99_mps2: self.accel.percentile(99.0),
            planned_robot_ticks: count_u32(planned),
            accel_planned_peak_mps2: peak(&self.accel_planned),
            accel_planned_p99_mps2: self.accel_planned.percentile(99.0),
            accel_within_limit_share: within,
            min_target_distance_m: if self.min_target_distance.is_finite() {
                self.min_target_distance
            } else {
                f64::NAN
            },
            share_beyond_standoff: limits.standoff.map(|_| share(self.beyond, robot_ticks)),
            share_below_half_standoff: limits.standoff.map(|_| share(self.below_half, robot_ticks)),
            path_length_m,
            path_length_mean_m,
            share_at_speed_limit: share(self.at_speed, robot_ticks),
            share_at_accel_limit: limits.accel.map(|_| share(self.at_accel, robot_ticks)),
            share_at_rest: share(self.at_rest, robot_ticks),
        }
    }
}

#[cfg(test)]
#[allow(
    clippy::float_cmp,
    reason = "counts over hand-built paths, exact by construction"
)]
mod tests {
    use nalgebra::Vector2;
    use protocol::Status;

    use super::*;
    use crate::session::TargetRecord;

    const DT: f64 = 0.1;

    fn robot(x: f64, y: f64, u: [f64; 2]) -> RobotRecord {
        RobotRecord {
            position: Vector2::new(x, y),
            applied: u,
            sensor_ok: true,
            attacked: false,
            jammed: false,
            c_star: 0.0,
            stuck: false,
        }
    }

    /// One robot (or more) following velocities from `start`, with targets fixed at `targets`.
    fn run(
        starts: &[[f64; 2]],
        velocities: &[Vec<[f64; 2]>],
        targets: &[[f64; 2]],
    ) -> Vec<TickRecord> {
        let n = velocities[0].len();
        let mut pos: Vec<Vector2<f64>> = starts.iter().map(|&p| Vector2::from(p)).collect();
        (0..n)
            .map(|k| {
                let robots = pos
                    .iter_mut()
                    .zip(velocities)
                    .map(|(p, v)| {
                        let r = robot(p.x, p.y, v[k]);
                        *p += Vector2::from(v[k]) * DT;
                        r
                    })
                    .collect();
                TickRecord {
                    tick: count_u32(k),
                    time: k as f64 * DT,
                    robots,
                    targets: targets
                        .iter()
                        .map(|&g| TargetRecord {
                            truth: Vector2::from(g),
                            estimate: Vector2::from(g),
                            covariance: [[0.05, 0.0], [0.0, 0.05]],
                            trace: 0.1,
                        })
                        .collect(),
                    answer: Answer::Planned(Status::Solved),
                    iterations: 1,
                    cost: 0,
                    round_trip_us: 0,
                    risk: Vec::new(),
                    zones: Vec::new(),
                }
            })
            .collect()
    }

    fn paper(u_max: f64) -> MotionLimits {
        MotionLimits {
            speed: SpeedBound::Box(u_max),
            accel: None,
            standoff: None,
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn a_square_turns_four_times_by_90_degrees_and_none_counts_as_over_90() {
        // 5 ticks per side at 0.5 m/s: a square of side 0.25 m, 20 ticks, 4 sides.
        let sides = [[0.5, 0.0], [0.0, 0.5], [-0.5, 0.0], [0.0, -0.5]];
        let v: Vec<[f64; 2]> = sides.iter().flat_map(|&u| [u; 5]).collect();
        let m = MotionSummary::of_ticks(&run(&[[0.0, 0.0]], &[v], &[]), DT, &paper(1.0));
        assert_eq!(m.robot_ticks, 20);
        assert_eq!(m.moving_pairs, 19);
        assert_eq!(m.turns_over_90_share, 0.0);
        // Three 90° corners among 19 pairs (the fourth closes the square after the run).
        assert!(
            close(m.mean_turn_deg, 3.0 * 90.0 / 19.0),
            "{}",
            m.mean_turn_deg
        );
        assert!(close(m.path_length_m[0], 1.0));
        assert!(close(m.path_length_mean_m, 1.0));
        // A corner changes the velocity by 0.5·√2 m/s in 0.1 s; the start, 0.5 m/s.
        assert!(close(m.accel_peak_mps2, 0.5 * 2f64.sqrt() / DT));
        assert_eq!(m.share_at_rest, 0.0);
        assert_eq!(m.share_at_speed_limit, 0.0);
        assert!(m.min_target_distance_m.is_nan(), "no target");
        assert_eq!(m.accel_within_limit_share, None);
        assert_eq!(m.share_beyond_standoff, None);
        // Four corners, now inside the run: every fourth pair is a 90° turn.
        let v: Vec<[f64; 2]> = sides.iter().cycle().take(8).flat_map(|&u| [u; 2]).collect();
        let m = MotionSummary::of_ticks(&run(&[[0.0, 0.0]], &[v], &[]), DT, &paper(0.5));
        assert_eq!(m.moving_pairs, 15);
        assert_eq!(m.turns_over_90_share, 0.0);
        assert!(close(m.mean_turn_deg, 7.0 * 90.0 / 15.0));
        assert_eq!(
            m.share_at_speed_limit, 1.0,
            "every tick on one axis at u_max"
        );
    }

    #[test]
    fn a_robot_reversing_turns_by_180_degrees_with_an_acceleration_of_2v_over_dt() {
        let v = 0.8;
        let u: Vec<[f64; 2]> = [[v, 0.0]; 3].into_iter().chain([[-v, 0.0]; 3]).collect();
        let limits = MotionLimits {
            speed: SpeedBound::Norm(0.8),
            accel: Some(2.0 * v / DT),
            standoff: None,
        };
        let m = MotionSummary::of_ticks(&run(&[[0.0, 0.0]], &[u], &[]), DT, &limits);
        assert_eq!(m.moving_pairs, 5);
        assert!(close(m.turns_over_90_share, 1.0 / 5.0));
        assert!(close(m.mean_turn_deg, 180.0 / 5.0));
        assert!(close(m.accel_peak_mps2, 2.0 * v / DT));
        // Every tick is planned, the start from rest (8 m/s²) included.
        assert_eq!(m.planned_robot_ticks, 6);
        assert!(close(m.accel_planned_peak_mps2, 2.0 * v / DT));
        assert_eq!(m.accel_within_limit_share, Some(1.0), "exactly at a_max");
        // The reversal (16 m/s²) is at the limit; the start (8 m/s²) is not.
        assert!(close(m.share_at_accel_limit.unwrap(), 1.0 / 6.0));
        assert_eq!(m.share_at_speed_limit, 1.0);
        // Just under the reversal's acceleration: beyond the tolerance, out of the limit.
        let tighter = MotionLimits {
            accel: Some(2.0 * v / DT * (1.0 - 1e-5)),
            ..limits
        };
        let u: Vec<[f64; 2]> = [[v, 0.0]; 3].into_iter().chain([[-v, 0.0]; 3]).collect();
        let m = MotionSummary::of_ticks(&run(&[[0.0, 0.0]], &[u], &[]), DT, &tighter);
        assert!(close(m.accel_within_limit_share.unwrap(), 5.0 / 6.0));
    }

    #[test]
    fn the_box_corner_is_at_the_speed_limit_and_the_norm_bound_sees_it_beyond() {
        let u = vec![[1.0, 1.0], [0.5, 0.995], [0.5, 0.5], [0.0, 0.0]];
        let ticks = run(&[[0.0, 0.0]], &[u], &[]);
        let m = MotionSummary::of_ticks(&ticks, DT, &paper(1.0));
        assert!(close(m.share_at_speed_limit, 2.0 / 4.0));
        assert!(close(m.share_at_rest, 1.0 / 4.0));
        let norm = MotionLimits {
            speed: SpeedBound::Norm(1.0),
            ..paper(1.0)
        };
        let m = MotionSummary::of_ticks(&ticks, DT, &norm);
        // ‖(1, 1)‖ = 1.41 and ‖(0.5, 0.995)‖ = 1.11 are beyond; ‖(0.5, 0.5)‖ = 0.71 is not.
        assert!(close(m.share_at_speed_limit, 2.0 / 4.0));
        // At rest after moving: the last tick is no moving pair.
        assert_eq!(m.moving_pairs, 2);
    }

    #[test]
    fn distances_to_targets_count_the_nearest_true_target_per_robot_tick() {
        // Robot 0 walks along y = 0 towards a target at (1, 0), 0.1 m per tick, from x = 0;
        // robot 1 stays at (0, 5), 1 m from the second target at (0, 4).
        let walk = vec![[1.0, 0.0]; 10];
        let rest = vec![[0.0, 0.0]; 10];
        let ticks = run(
            &[[0.0, 0.0], [0.0, 5.0]],
            &[walk, rest],
            &[[1.0, 0.0], [0.0, 4.0]],
        );
        let limits = MotionLimits {
            standoff: Some(0.5),
            ..paper(1.0)
        };
        let m = MotionSummary::of_ticks(&ticks, DT, &limits);
        assert_eq!(m.robot_ticks, 20);
        // Robot 0 starts the ticks at x = 0, 0.1, …, 0.9: the last is 0.1 m from its target.
        assert!(close(m.min_target_distance_m, 0.1));
        // Distances 1.0 … 0.5 (6 ticks, rounding aside) are ≥ d_s; robot 1 always is.
        let beyond = m.share_beyond_standoff.unwrap();
        assert!(close(beyond, (5.0 + 10.0) / 20.0) || close(beyond, (6.0 + 10.0) / 20.0));
        // Below 0.25 m: x = 0.8 and 0.9 (x = 0.75 is not a tick).
        assert!(close(m.share_below_half_standoff.unwrap(), 2.0 / 20.0));
        assert!(close(m.path_length_m[0], 1.0));
        assert_eq!(m.path_length_m[1], 0.0);
        assert!(close(m.path_length_mean_m, 0.5));
        assert!(close(m.share_at_rest, 0.5));
        assert_eq!(m.share_at_speed_limit, 0.5);
    }

    #[test]
    fn a_failsafe_stop_counts_in_every_figure_but_the_planned_ones() {
        let v = 0.5;
        let u = vec![[v, 0.0], [v, 0.0], [0.0, 0.0], [v, 0.0], [v, 0.0], [v, 0.0]];
        let mut ticks = run(&[[0.0, 0.0]], &[u], &[]);
        // Tick 2: no answer, every robot stops.
        ticks[2].answer = Answer::NoReply;
        let limits = MotionLimits {
            accel: Some(1.0),
            ..paper(1.0)
        };
        let m = MotionSummary::of_ticks(&ticks, DT, &limits);
        // Every tick: 5 m/s² at ticks 0, 2 and 3.
        assert!(close(m.accel_peak_mps2, v / DT));
        assert!(close(m.share_at_accel_limit.unwrap(), 3.0 / 6.0));
        // Planned: every tick but the stop. The start from rest and the resumption after the
        // stop (5 m/s² each) are over a_max = 1 m/s²; the stop itself is not counted.
        assert_eq!(m.planned_robot_ticks, 5);
        assert!(close(m.accel_planned_peak_mps2, v / DT));
        assert!(close(m.accel_within_limit_share.unwrap(), 3.0 / 5.0));
        // A jammed robot loses its command too.
        ticks[2].answer = Answer::Planned(Status::Solved);
        ticks[2].robots[0].jammed = true;
        let m = MotionSummary::of_ticks(&ticks, DT, &limits);
        assert_eq!(m.planned_robot_ticks, 5);
        // With the stop: moving pairs (0,1), (3,4), (4,5).
        assert_eq!(m.moving_pairs, 3);
        assert!(close(m.share_at_rest, 1.0 / 6.0));
    }

    #[test]
    fn a_runs_summary_carries_the_motion_of_its_log() {
        let s = Scenario::builtin(crate::scenario::DEFAULT_SCENARIO)
            .unwrap()
            .unwrap();
        let mut opts = crate::session::RunOptions::for_scenario(&s);
        opts.ticks = 12;
        let log = crate::report::metrics::run_inproc(&s, &opts).unwrap();
        let m = crate::report::output::Summary::of(&log, &s).motion;
        assert_eq!(m, MotionSummary::of(&log, &MotionLimits::of(&s)));
        assert_eq!(m.robot_ticks, count_u32(12 * s.robots.len()));
        // The path length is the distance between the logged positions, plus the last move.
        for (i, len) in m.path_length_m.iter().enumerate() {
            let logged: f64 = log
                .ticks
                .windows(2)
                .map(|w| (w[1].robots[i].position - w[0].robots[i].position).norm())
                .sum();
            let last = norm(log.ticks[11].robots[i].applied) * log.dt;
            assert!(
                (len - logged - last).abs() < 1e-9,
                "robot {i}: {len} vs {logged}"
            );
        }
        assert!(m.min_target_distance_m > 0.0 && m.accel_peak_mps2 >= m.accel_p99_mps2);
    }

    #[test]
    fn an_empty_run_has_no_figures_and_the_limits_come_from_the_mission() {
        let m = MotionSummary::of_ticks(&[], DT, &paper(1.0));
        assert_eq!(m.robot_ticks, 0);
        assert!(m.turns_over_90_share.is_nan() && m.accel_p99_mps2.is_nan());
        assert!(m.share_at_rest.is_nan() && m.path_length_mean_m.is_nan());
        let s = Scenario::builtin(crate::scenario::DEFAULT_SCENARIO)
            .unwrap()
            .unwrap();
        assert_eq!(
            MotionLimits::of(&s),
            MotionLimits {
                speed: SpeedBound::Norm(1.0),
                accel: Some(2.0),
                standoff: Some(0.5)
            }
        );
        let mut paper_s = s.clone();
        paper_s.mission.formulation = crate::mission::Formulation::Paper;
        assert_eq!(MotionLimits::of(&paper_s), paper(1.0));
        let json = serde_json::to_value(&m).unwrap();
        assert_eq!(json["limits"]["speed"]["kind"], "box");
        assert!(json["accel_within_limit_share"].is_null());
        assert!(json["accel_p99_mps2"].is_null(), "NaN is null");
    }
}
