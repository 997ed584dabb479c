//! The world: targets, robots, sensors and the danger zones' attacks. It knows the truth the
//! planner never sees (the zones' true centres, the targets' true positions).
//!
//! One tick at time `t = k·dt`, in this order:
//! 1. [`World::observe`]: the attacks at the current positions, then the measurements:
//!    - **sensor damage** (sensing zone, Sec. II-A): a robot inside a true sensing disc
//!      (`‖x_i − x_S‖ ≤ r`) has its sensor damaged and makes no measurement. *Recovery rule:* it
//!      recovers one tick after it leaves the disc, so `sensor_ok(k) = ¬inside(k) ∧ ¬inside(k−1)`;
//!    - **jamming** (communication zone, Sec. II-B): a robot is jammed for the tick when, for a
//!      true jammer, `a / c* < δ2` (eq. 3, 6), with `a` its distance to the jammer and `c*` its
//!      distance to its farthest neighbour within `comm_range`. A robot without neighbours has
//!      no link to jam (`c* = 0`). A jammed robot's measurements and its command are lost this
//!      tick, and the world reports `link_ok = false` in the next tick's input;
//!    - **measurements**: every robot whose sensor works and that is not jammed measures every
//!      target: range and bearing with noise `R(d) = diag(1/a(d), 1/b(d))` from
//!      [`planner::measurement::information`] at `d = √(‖x − t‖² + 1e-4)`, the planner's
//!      geometry; the noiseless value is [`planner::measurement::predict`].
//! 2. The host exchanges the tick with the planner.
//! 3. [`World::advance`]: each robot applies the command it received this tick within its
//!    limits (single integrator, `x ← x + dt·u`): clamped to the speed bound (per axis for the
//!    paper's box, scaled onto the disc for a norm bound), then, with an acceleration bound,
//!    moved toward its current velocity v until ‖u − v‖ ≤ a_max·dt (on the segment from v, so
//!    it stays within the speed bound when v is; [`planner::retreat::within_limits`]). A robot
//!    that received none (jammed, or the planner did not answer) applies its failsafe
//!    (`limits.failsafe`, [`planner::retreat::failsafe_velocity`], from the Config it knows on
//!    board): under "hold", and under "retreat" before its `failsafe_after`-th tick in a row
//!    without a command, it stops at once (velocity 0); from then on it retreats from the
//!    zone means it knows, within its limits. Then the targets move. The velocity a robot
//!    applied is what it reports next tick.
//!
//! The sensor takes no measurement of a target nearer than its minimum range
//! (`sensor.min_range`), as real range–bearing sensors do not.
//!
//! Randomness: one seed fixes the run. Separate ChaCha8 streams of that seed draw the zones'
//! true centres (once, from N(μ, Σ)), the planner's prior means, the sensor noise and the
//! targets' random walks, so that changing, say, a target's motion does not move the zones.
//! The sensor noise is drawn for every robot–target pair every tick, measured or not.
//!
//! Parts: [`zones`](TrueSensingZone) (where the zones really are and whom they attack),
//! [`target`](Target) (a target's motion), `random` (the seed's streams and Gaussian draws);
//! this module holds the robots, the sensors and the tick.

mod random;
mod target;
mod zones;

use nalgebra::{Vector2, Vector4};
use planner::measurement::{information, predict, wrap_angle, GEOMETRY_EPS};
use planner::model::{Config, RobotLimits, SensorModel};
use planner::retreat::failsafe_velocity;
pub use planner::retreat::within_limits;
use rand_chacha::ChaCha8Rng;

use crate::scenario::Scenario;
use random::{
    gaussian2, normal2, offset2, stream, STREAM_PRIORS, STREAM_SENSOR, STREAM_TARGETS, STREAM_ZONES,
};
pub use target::Target;
pub use zones::{TrueCommZone, TrueSensingZone};

/// A robot's true state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Robot {
    /// Position (m).
    pub position: Vector2<f64>,
    /// The velocity it applied last tick (m/s): what it has now.
    pub velocity: Vector2<f64>,
    /// Inside a true sensing disc at the last observation.
    inside_last: bool,
    /// Jammed at the last observation.
    jammed_last: bool,
    /// Ticks in a row it received no command (its failsafe's k).
    uncommanded: u32,
}

/// One robot's view of the tick, as [`World::observe`] found it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotObservation {
    /// Position (m).
    pub position: Vector2<f64>,
    /// Velocity (m/s), what the robot reports as its u_prev.
    pub velocity: Vector2<f64>,
    /// Inside a true sensing disc now.
    pub inside_sensing: bool,
    /// The sensor works (see the recovery rule in the module docs).
    pub sensor_ok: bool,
    /// Jammed this tick: its measurements and command are lost.
    pub jammed: bool,
    /// What the input reports: the link worked last tick (the robot was not jammed).
    pub link_ok_reported: bool,
    /// Distance to the farthest neighbour within `comm_range` (m); 0 without neighbours.
    pub c_star: f64,
}

/// One delivered measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldMeasurement {
    /// Robot index.
    pub robot: u8,
    /// Target index.
    pub target: u8,
    /// Range (m), ≥ 0.
    pub range: f64,
    /// Bearing (rad), world frame, in (−π, π].
    pub bearing: f64,
}

/// What the world shows at one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Tick index k.
    pub tick: u32,
    /// Time k·dt (s).
    pub time: f64,
    /// Per robot.
    pub robots: Vec<RobotObservation>,
    /// Measurements that reach the planner (not from a damaged or jammed robot).
    pub measurements: Vec<WorldMeasurement>,
}

/// c* of robot `i` among robots at `positions` (eq. 6): the distance to its farthest
/// neighbour within `comm_range`, 0 without any. [`World::c_star`], and the figures drawn from
/// a run folder's positions ([`crate::report::run_folder`]).
pub fn c_star_among(
    positions: impl Iterator<Item = Vector2<f64>> + Clone,
    i: usize,
    comm_range: f64,
) -> f64 {
    let Some(xi) = positions.clone().nth(i) else {
        return 0.0;
    };
    positions
        .enumerate()
        .filter(|&(j, _)| j != i)
        .map(|(_, p)| (p - xi).norm())
        .filter(|&c| c <= comm_range)
        .fold(0.0, f64::max)
}

/// The world simulation.
#[derive(Debug, Clone)]
pub struct World {
    dt: f64,
    limits: RobotLimits<f64>,
    comm_range: f64,
    sensor: SensorModel<f64>,
    min_range: f64,
    tick: u32,
    /// Robots' truth.
    pub robots: Vec<Robot>,
    /// Targets' truth.
    pub targets: Vec<Target>,
    /// The sensing zones' true centres, drawn once.
    pub sensing_zones: Vec<TrueSensingZone>,
    /// The jammers' true positions, drawn once.
    pub comm_zones: Vec<TrueCommZone>,
    /// The planner's prior means, drawn once (the true start state plus prior noise).
    pub prior_means: Vec<Vector4<f64>>,
    /// What a robot knows on board for its failsafe: the scenario's Config (its limits, the
    /// zones' means and covariances). `None` only for a scenario that does not validate, whose
    /// robots then hold.
    onboard: Option<Config<f64>>,
    sensor_rng: ChaCha8Rng,
    target_rng: ChaCha8Rng,
}

impl World {
    /// The world of a (validated) scenario for one seed.
    pub fn new(s: &Scenario, seed: u64) -> World {
        let mut zones = stream(seed, STREAM_ZONES);
        let sensing_zones = s
            .mission
            .sensing_zones
            .iter()
            .enumerate()
            .map(|(i, z)| TrueSensingZone {
                centre: match s.truth_offset.sensing.get(i) {
                    Some(&k) => offset2(&mut zones, z.mean, &z.cov, k),
                    None => gaussian2(&mut zones, z.mean, &z.cov),
                },
                radius: z.radius,
            })
            .collect();
        let comm_zones = s
            .mission
            .comm_zones
            .iter()
            .enumerate()
            .map(|(i, z)| TrueCommZone {
                centre: match s.truth_offset.comm.get(i) {
                    Some(&k) => offset2(&mut zones, z.mean, &z.cov, k),
                    None => gaussian2(&mut zones, z.mean, &z.cov),
                },
                delta: z.delta,
            })
            .collect();
        let mut priors = stream(seed, STREAM_PRIORS);
        let prior_means = (0..s.targets.len())
            .map(|i| {
                let [sp, sv] = s.targets[i].prior_std;
                let (p, v) = (normal2(&mut priors), normal2(&mut priors));
                s.true_start_state(i) + Vector4::new(sp * p.x, sp * p.y, sv * v.x, sv * v.y)
            })
            .collect();
        World {
            dt: s.mission.dt,
            limits: s.mission.limits(),
            comm_range: s.mission.comm_range,
            min_range: s.mission.min_range(),
            sensor: SensorModel {
                range_peak: s.mission.sensor.range_peak,
                range_shape: s.mission.sensor.range_shape,
                bearing_peak: s.mission.sensor.bearing_peak,
                bearing_shape: s.mission.sensor.bearing_shape,
            },
            tick: 0,
            robots: s
                .robots
                .iter()
                .map(|r| Robot {
                    position: Vector2::from(r.position),
                    velocity: Vector2::zeros(),
                    inside_last: false,
                    jammed_last: false,
                    uncommanded: 0,
                })
                .collect(),
            targets: (0..s.targets.len())
                .map(|i| {
                    let x = s.true_start_state(i);
                    Target::new(x, s.targets[i].motion)
                })
                .collect(),
            sensing_zones,
            comm_zones,
            prior_means,
            onboard: s.config().ok(),
            sensor_rng: stream(seed, STREAM_SENSOR),
            target_rng: stream(seed, STREAM_TARGETS),
        }
    }

    /// The current tick index.
    pub fn tick(&self) -> u32 {
        self.tick
    }

    /// The current time (s).
    pub fn time(&self) -> f64 {
        f64::from(self.tick) * self.dt
    }

    /// Distance to the farthest neighbour within `comm_range` (c*, eq. 6), 0 without any.
    pub fn c_star(&self, i: usize) -> f64 {
        c_star_among(self.robots.iter().map(|r| r.position), i, self.comm_range)
    }

    /// The attacks at the current positions and this tick's measurements (module docs, step 1).
    #[allow(
        clippy::cast_possible_truncation,
        reason = "robot and target indices < MAX_ROBOTS, MAX_TARGETS ≤ 255 (Scenario::validate)"
    )]
    pub fn observe(&mut self) -> Observation {
        let mut robots = Vec::with_capacity(self.robots.len());
        for i in 0..self.robots.len() {
            let x = self.robots[i].position;
            let inside = self.sensing_zones.iter().any(|z| z.damages(&x));
            let c_star = self.c_star(i);
            let jammed = self.comm_zones.iter().any(|z| z.jams(&x, c_star));
            let r = &self.robots[i];
            robots.push(RobotObservation {
                position: x,
                velocity: r.velocity,
                inside_sensing: inside,
                sensor_ok: !inside && !r.inside_last,
                jammed,
                link_ok_reported: !r.jammed_last,
                c_star,
            });
        }
        let mut measurements = Vec::new();
        for (i, obs) in robots.iter().enumerate() {
            for (j, t) in self.targets.iter().enumerate() {
                let noise = normal2(&mut self.sensor_rng);
                if !obs.sensor_ok || obs.jammed {
                    continue;
                }
                if (t.position - obs.position).norm() < self.min_range {
                    continue;
                }
                let d = ((t.position - obs.position).norm_squared() + GEOMETRY_EPS).sqrt();
                let (a, b) = information(&self.sensor, d);
                let z = predict(&obs.position, &t.position);
                measurements.push(WorldMeasurement {
                    robot: i as u8,
                    target: j as u8,
                    range: (z.x + noise.x / a.sqrt()).max(0.0),
                    bearing: wrap_angle(z.y + noise.y / b.sqrt()),
                });
            }
        }
        for (r, o) in self.robots.iter_mut().zip(&robots) {
            r.inside_last = o.inside_sensing;
            r.jammed_last = o.jammed;
        }
        Observation {
            tick: self.tick,
            time: self.time(),
            robots,
            measurements,
        }
    }

    /// Applies the commands (m/s) and moves the targets (module docs, step 3). `None` for a
    /// robot means it received no command: it stops. Returns the velocities applied.
    pub fn advance(&mut self, commands: &[Option<[f64; 2]>]) -> Vec<[f64; 2]> {
        let mut applied = Vec::with_capacity(self.robots.len());
        let (limits, dt) = (self.limits, self.dt);
        for (i, r) in self.robots.iter_mut().enumerate() {
            let command = commands
                .get(i)
                .copied()
                .flatten()
                .filter(|u| u.iter().all(|v| v.is_finite()));
            let u = match command {
                Some(u) => {
                    r.uncommanded = 0;
                    within_limits(Vector2::from(u), r.velocity, &limits, dt)
                }
                None => {
                    r.uncommanded = r.uncommanded.saturating_add(1);
                    self.onboard.as_ref().map_or_else(Vector2::zeros, |c| {
                        failsafe_velocity(c, &r.position, &r.velocity, r.uncommanded)
                    })
                }
            };
            r.position += u * dt;
            r.velocity = u;
            applied.push([u.x, u.y]);
        }
        for t in self.targets.iter_mut() {
            t.advance(self.dt, &mut self.target_rng);
        }
        self.tick += 1;
        applied
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp, reason = "clamped and zeroed commands are exact")]
mod tests {
    use super::*;
    use crate::scenario::{TargetMotion, DEFAULT_SCENARIO};
    use planner::model::SpeedLimit;

    /// fig3 in the paper's formulation (a per-axis box, no acceleration bound).
    fn fig3() -> Scenario {
        let mut s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        s.mission.formulation = crate::mission::Formulation::Paper;
        s
    }

    #[test]
    fn flyable_robots_keep_their_speed_and_acceleration_bounds() {
        let mut s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        // Robots that hold without a command (the retreat: the next test).
        s.mission.limits.failsafe = Some(crate::mission::FailsafeKind::Hold);
        let limits = s.mission.limits();
        assert_eq!(limits.speed, SpeedLimit::Norm(1.0));
        assert_eq!(limits.accel, Some(2.0));
        let mut w = World::new(&s, 1);
        // From rest, a command of 5 m/s along x gets a_max·dt = 0.2 m/s of it.
        let a = w.advance(&[Some([5.0, 0.0]), Some([0.1, 0.1]), None, None]);
        assert!(
            (a[0][0] - 0.2).abs() < 1e-12 && a[0][1] == 0.0,
            "{:?}",
            a[0]
        );
        assert_eq!(a[1], [0.1, 0.1]);
        assert_eq!(w.robots[0].velocity, Vector2::new(a[0][0], 0.0));
        // Ten ticks of full command: the speed saturates on the disc, not a box corner.
        let mut last = a[0];
        for _ in 0..10 {
            last = w.advance(&[Some([5.0, 5.0]), None, None, None])[0];
        }
        let speed = Vector2::from(last).norm();
        assert!((speed - 1.0).abs() < 1e-12, "{last:?}");
        // A stop is at once: the velocity reported next is zero.
        w.advance(&[None, None, None, None]);
        assert_eq!(w.robots[0].velocity, Vector2::zeros());
        assert_eq!(w.observe().robots[0].velocity, Vector2::zeros());
    }

    #[test]
    fn no_measurement_is_taken_inside_the_minimum_range() {
        let s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        assert_eq!(s.mission.min_range(), 0.2);
        let mut w = World::new(&s, 1);
        w.robots[0].position = w.targets[0].position + Vector2::new(0.15, 0.0);
        w.robots[1].position = w.targets[0].position + Vector2::new(0.25, 0.0);
        let o = w.observe();
        let seen = |r: u8| o.measurements.iter().any(|m| m.robot == r && m.target == 0);
        assert!(!seen(0), "measured inside the minimum range");
        assert!(seen(1), "not measured outside it");
    }

    #[test]
    fn a_seed_fixes_the_world_and_another_seed_changes_it() {
        let s = fig3();
        let (mut a, mut b, mut c) = (World::new(&s, 7), World::new(&s, 7), World::new(&s, 8));
        assert_eq!(a.comm_zones, b.comm_zones);
        assert_ne!(a.comm_zones, c.comm_zones);
        for _ in 0..20 {
            assert_eq!(a.observe(), b.observe());
            let _ = c.observe();
            a.advance(&[]);
            b.advance(&[]);
            c.advance(&[]);
        }
    }

    #[test]
    fn a_circling_target_stays_on_its_circle_counter_clockwise() {
        let s = fig3();
        let mut w = World::new(&s, 1);
        let TargetMotion::Circle { centre, .. } = s.targets[0].motion else {
            panic!()
        };
        let c = Vector2::from(centre);
        let r0 = (w.targets[0].position - c).norm();
        for _ in 0..100 {
            let before = w.targets[0].position - c;
            w.advance(&[]);
            let after = w.targets[0].position - c;
            assert!(((after).norm() - r0).abs() < 1e-9);
            assert!(before.x * after.y - before.y * after.x > 0.0);
        }
    }

    #[test]
    fn robots_apply_clamped_commands_and_stop_without_one() {
        let s = fig3();
        let mut w = World::new(&s, 1);
        let x0: Vec<_> = w.robots.iter().map(|r| r.position).collect();
        let applied = w.advance(&[Some([5.0, -0.5]), None, Some([f64::NAN, 0.0])]);
        assert_eq!(applied[0], [1.0, -0.5]);
        assert_eq!(applied[1], [0.0, 0.0]);
        assert_eq!(applied[2], [0.0, 0.0]);
        assert_eq!(applied[3], [0.0, 0.0]);
        assert!((w.robots[0].position - x0[0] - Vector2::new(0.1, -0.05)).norm() < 1e-12);
        assert_eq!(w.robots[1].position, x0[1]);
    }

    #[test]
    fn sensor_damage_lasts_one_tick_past_leaving_the_disc() {
        let s = fig3();
        let mut w = World::new(&s, 1);
        w.sensing_zones.push(TrueSensingZone {
            centre: w.robots[0].position,
            radius: 0.05,
        });
        let o = w.observe();
        assert!(o.robots[0].inside_sensing && !o.robots[0].sensor_ok);
        assert!(o.measurements.iter().all(|m| m.robot != 0));
        assert!(o.robots[1].sensor_ok);
        w.advance(&[Some([1.0, 0.0])]);
        let o = w.observe();
        assert!(
            !o.robots[0].inside_sensing && !o.robots[0].sensor_ok,
            "one more tick"
        );
        w.advance(&[]);
        let o = w.observe();
        assert!(o.robots[0].sensor_ok, "recovered");
        assert!(o.measurements.iter().any(|m| m.robot == 0));
    }

    #[test]
    fn a_robot_near_a_jammer_relative_to_its_neighbours_is_jammed_and_reported_next_tick() {
        let s = fig3();
        let mut w = World::new(&s, 1);
        // Robot 0 sits 0.2 m from the jammer; its farthest neighbour is 3 m away: 0.2/3 < δ2.
        w.comm_zones[0].centre = w.robots[0].position + Vector2::new(0.0, 0.2);
        let o = w.observe();
        assert!((o.robots[0].c_star - 3.0).abs() < 1e-12);
        assert!(o.robots[0].jammed && o.robots[0].link_ok_reported);
        assert!(!o.robots[3].jammed);
        assert!(o.measurements.iter().all(|m| m.robot != 0));
        w.advance(&[]);
        let o = w.observe();
        assert!(!o.robots[0].link_ok_reported);
    }

    #[test]
    fn a_jammed_flyable_robot_retreats_within_its_limits_and_a_paper_robot_holds() {
        let s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        let mean = Vector2::from(s.mission.comm_zones[0].mean);
        let mut w = World::new(&s, 1);
        // Robot 0 1 m from the jammer's mean (inside its reach, 0.4·8 + 3·0.22 m), jammed.
        w.robots[0].position = mean + Vector2::new(0.0, -1.0);
        w.comm_zones[0].centre = mean;
        let o = w.observe();
        assert!(o.robots[0].jammed, "{:?}", o.robots[0]);
        let before = (w.robots[0].position - mean).norm();
        let mut speeds = Vec::new();
        for _ in 0..8 {
            let a = w.advance(&[None, Some([0.0, 0.0]), Some([0.0, 0.0]), Some([0.0, 0.0])]);
            speeds.push(Vector2::from(a[0]).norm());
        }
        // Straight away from the mean (−y), speeding up by a_max·dt = 0.2 m/s per tick to
        // v_max = 1 m/s: 0.2 + 0.4 + … + 1.0 + 1.0 + 1.0 m/s · 0.1 s = 0.6 m.
        let x = w.robots[0].position;
        assert!(x.x.abs() < 1e-12 && x.y < mean.y, "{x:?}");
        assert!(
            ((x - mean).norm() - before - 0.6).abs() < 1e-9,
            "{}",
            (x - mean).norm() - before
        );
        for (k, v) in speeds.iter().enumerate() {
            let want = (0.2 * (k as f64 + 1.0)).min(1.0);
            assert!((v - want).abs() < 1e-9, "tick {k}: {v} m/s, want {want}");
        }
        // The paper's robot stops at once and stays.
        let mut s = s;
        s.mission.formulation = crate::mission::Formulation::Paper;
        let mut w = World::new(&s, 1);
        w.robots[0].position = mean + Vector2::new(0.0, -1.0);
        let x0 = w.robots[0].position;
        for _ in 0..8 {
            assert_eq!(w.advance(&[None])[0], [0.0, 0.0]);
        }
        assert_eq!(w.robots[0].position, x0);
    }

    #[test]
    fn a_retreat_waits_for_failsafe_after_ticks_and_a_command_resets_the_count() {
        let mut s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        s.mission.limits.failsafe_after = Some(3);
        let mean = Vector2::from(s.mission.comm_zones[0].mean);
        let mut w = World::new(&s, 1);
        w.robots[0].position = mean + Vector2::new(1.0, 0.0);
        let moved = |w: &mut World, cmd: Option<[f64; 2]>| Vector2::from(w.advance(&[cmd])[0]);
        assert_eq!(moved(&mut w, None), Vector2::zeros());
        assert_eq!(moved(&mut w, None), Vector2::zeros());
        assert!(moved(&mut w, None).x > 0.0, "the third tick retreats");
        // A command in between starts the count again.
        let _ = moved(&mut w, Some([0.0, 0.0]));
        assert_eq!(moved(&mut w, None), Vector2::zeros());
        assert_eq!(moved(&mut w, None), Vector2::zeros());
        assert!(moved(&mut w, None).x > 0.0);
    }

    #[test]
    fn a_robot_without_neighbours_cannot_be_jammed() {
        let mut s = fig3();
        s.mission.comm_range = 0.1;
        let mut w = World::new(&s, 1);
        w.comm_zones[0].centre = w.robots[0].position;
        let o = w.observe();
        assert_eq!(o.robots[0].c_star, 0.0);
        assert!(!o.robots[0].jammed);
    }

    #[test]
    fn measurement_noise_follows_the_planners_model() {
        // Robot at distance d from a still target: the sample variance of range and bearing
        // matches 1/a(d), 1/b(d).
        let mut s = fig3();
        s.robots.truncate(1);
        s.robots[0].position = [0.0, 0.0];
        s.targets.truncate(1);
        s.targets[0].position = [3.0, 4.0];
        s.targets[0].motion = TargetMotion::RandomWalk { sigma: 0.0 };
        s.mission.comm_zones.clear();
        s.mission.sensor = crate::mission::SensorFile::default();
        let mut w = World::new(&s, 3);
        let n = 20_000;
        let (mut sr, mut sb) = (0.0, 0.0);
        let bearing = 4.0f64.atan2(3.0);
        for _ in 0..n {
            let o = w.observe();
            let m = o.measurements[0];
            sr += (m.range - 5.0).powi(2);
            sb += (m.bearing - bearing).powi(2);
        }
        let d = (25.0 + GEOMETRY_EPS).sqrt();
        let (a, b) = information(&w.sensor, d);
        let (vr, vb) = (sr / n as f64, sb / n as f64);
        assert!(
            (vr * a - 1.0).abs() < 0.05,
            "range variance {vr} vs {}",
            1.0 / a
        );
        assert!(
            (vb * b - 1.0).abs() < 0.05,
            "bearing variance {vb} vs {}",
            1.0 / b
        );
    }
}
