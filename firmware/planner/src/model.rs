//! The planner's model: robots, sensor, targets, danger zones, weights; and its validation.
//!
//! A [`Config`] is everything the planner knows about the mission. It arrives over the wire
//! (or from a JSON/TOML file on the host), so [`Config::validate`] checks every field before
//! the planner accepts it, and each rejection is a [`ConfigError`] that names the field, e.g.
//! `sensing_zones[1].cov: not positive definite`.

use core::fmt;

use protocol::describe::{self, Coded, Describe, Sink};

use heapless::Vec;
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};

use crate::capacity::{index_u8, MAX_COMM_ZONES, MAX_ROBOTS, MAX_SENSING_ZONES, MAX_TARGETS};
use crate::Real;

/// The mission's defaults, defined here once: [`Config::new`], [`SensorModel::default`] and
/// [`SolverSettings::default`] use them, and so do the host's scenario and problem files.
pub mod defaults {
    /// w1, weight of the trace (eq. 14a).
    pub const W_TRACE: f64 = 1.0;
    /// w2, weight of the control effort (eq. 14a).
    pub const W_CONTROL: f64 = 0.1;
    /// η of the smoothed norm √(‖u‖² + η²) (m/s).
    pub const ETA: f64 = 1e-4;
    /// q, the EKF's process noise per second (m²/s).
    pub const PROCESS_NOISE: f64 = 0.01;
    /// Neighbour range (m).
    pub const COMM_RANGE: f64 = 10.0;
    /// d_min between robots' next positions (m).
    pub const MIN_SEPARATION: f64 = 0.2;
    /// The sensor's peak information, range and bearing alike (1/m², 1/rad²).
    pub const SENSOR_PEAK: f64 = 15.0;
    /// The sensor's information decay rate, range and bearing alike (1/m).
    pub const SENSOR_SHAPE: f64 = 0.2;
    /// Newton iterations per tick.
    pub const MAX_ITERATIONS: u16 = 50;

    // The flyable robot's limits (docs/EXPERIMENTS.md, "Robot limits", says why these).
    /// v_max of the norm speed bound (m/s): a small quadrotor or ground robot indoors.
    pub const SPEED: f64 = 1.0;
    /// a_max (m/s²): about 0.2 g, which such a robot sustains in any direction.
    pub const ACCEL: f64 = 2.0;
    /// d_s, the standoff from every target's estimate (m): about a small robot's size plus
    /// the EKF's steady-state position error (docs/EXPERIMENTS.md, "Robot limits").
    pub const STANDOFF: f64 = 0.5;
    /// ε_s, the allowed probability of coming within a standoff's d_s of a target.
    pub const STANDOFF_EPS: f64 = 0.05;
    /// w3 of the flyable formulation, the weight of ‖u − u_prev‖² (`crate::problem`, "The
    /// smoothing terms"; docs/EXPERIMENTS.md, "Robot limits" says why this value).
    pub const W_SMOOTH: f64 = 0.02;
    /// w4 of the flyable formulation, the weight of a reversal (`crate::problem`, "The
    /// smoothing terms").
    pub const W_REVERSE: f64 = 10.0;
    /// The sensor's minimum range (m): no measurement is taken nearer (the world's sensor).
    pub const MIN_RANGE: f64 = 0.2;
    /// Ticks without a valid command before a robot's failsafe retreats
    /// ([`super::FailsafeMode::Retreat`]): at once, since a jammed robot loses its command
    /// on the tick it is jammed (docs/EXPERIMENTS.md, "The retreat failsafe").
    pub const FAILSAFE_AFTER: u8 = 1;
}

/// The bound on a robot's velocity command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SpeedLimit<F> {
    /// The paper's per-axis box `|u_x|, |u_y| ≤ u_max` (m/s): its corners are √2 faster.
    Box(F),
    /// `‖u‖ ≤ v_max` (m/s), a smooth convex constraint of the problem.
    Norm(F),
}

impl<F: Real> SpeedLimit<F> {
    /// The per-axis half-width of the command box: u_max, or v_max for the norm bound (the
    /// box around its disc).
    #[inline]
    pub fn per_axis(&self) -> F {
        match *self {
            SpeedLimit::Box(u) | SpeedLimit::Norm(u) => u,
        }
    }
}

/// Each robot keeps its next position at a distance d_s from every target's estimate:
/// `P(‖y_i − x_j‖ ≤ d_s) ≤ ε_s` with `x_j` the target's predicted position, built like eq. 11
/// on the target's predicted mean and position covariance ([`crate::risk`]); under an
/// acceleration bound, plus the robot's stopping distance (`crate::problem`, "The
/// braking-aware standoff").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Standoff<F> {
    /// d_s (m), > 0.
    pub distance: F,
    /// ε_s ∈ (0, 0.5).
    pub eps: F,
}

/// What a robot does on a tick without a valid command: it is jammed (its command is lost),
/// or the planner did not answer, or refused the tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailsafeMode {
    /// It stops and holds its position (the paper's: a robot without a command stops).
    Hold,
    /// After [`Failsafe::after_ticks`] ticks in a row without one, it moves away from the zone
    /// means it knows, within its speed and acceleration bounds, and holds where no zone is
    /// near ([`crate::retreat`]).
    Retreat,
}

/// A robot's failsafe (what it does without a valid command), the same for every robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Failsafe {
    /// Hold or retreat.
    pub mode: FailsafeMode,
    /// k ≥ 1: a robot retreats from its k-th tick in a row without a valid command; before,
    /// it holds. Ignored by [`FailsafeMode::Hold`].
    pub after_ticks: u8,
}

impl Failsafe {
    /// The paper's: hold.
    pub const HOLD: Failsafe = Failsafe {
        mode: FailsafeMode::Hold,
        after_ticks: defaults::FAILSAFE_AFTER,
    };

    /// Whether a robot without a valid command for `ticks` ticks in a row (this one included,
    /// ≥ 1) retreats.
    pub fn retreats(&self, ticks: u32) -> bool {
        self.mode == FailsafeMode::Retreat && ticks >= u32::from(self.after_ticks)
    }
}

/// What a robot can do, the same for every robot of the team.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotLimits<F> {
    /// The speed bound.
    pub speed: SpeedLimit<F>,
    /// a_max (m/s²): `‖u − u_prev‖ ≤ a_max·dt` with u_prev the velocity the robot reports;
    /// `None`: no bound (the paper's).
    pub accel: Option<F>,
    /// The standoff from targets; `None`: none (the paper's).
    pub standoff: Option<Standoff<F>>,
    /// What a robot does without a valid command.
    pub failsafe: Failsafe,
}

impl<F: Real> RobotLimits<F> {
    /// The paper's: a per-axis box, no acceleration bound, no standoff.
    pub fn paper(u_max: F) -> Self {
        Self {
            speed: SpeedLimit::Box(u_max),
            accel: None,
            standoff: None,
            failsafe: Failsafe::HOLD,
        }
    }

    /// Whether these are the paper's limits (a per-axis box and nothing else): the planner's
    /// speed-ups that change the solver's iterates (the constraint screening) are off under
    /// them, so that `formulation = "paper"` reproduces the paper's solver path.
    pub fn is_paper(&self) -> bool {
        matches!(self.speed, SpeedLimit::Box(_)) && self.accel.is_none() && self.standoff.is_none()
    }

    /// The flyable robot's defaults: the norm bound [`defaults::SPEED`], the acceleration
    /// bound [`defaults::ACCEL`] and the braking-aware standoff [`defaults::STANDOFF`] with
    /// ε_s = [`defaults::STANDOFF_EPS`] (docs/EXPERIMENTS.md, "Robot limits"), and the
    /// retreat failsafe after [`defaults::FAILSAFE_AFTER`] ticks.
    pub fn flyable() -> Self {
        Self {
            speed: SpeedLimit::Norm(F::lit(defaults::SPEED)),
            accel: Some(F::lit(defaults::ACCEL)),
            standoff: Some(Standoff {
                distance: F::lit(defaults::STANDOFF),
                eps: F::lit(defaults::STANDOFF_EPS),
            }),
            failsafe: Failsafe {
                mode: FailsafeMode::Retreat,
                after_ticks: defaults::FAILSAFE_AFTER,
            },
        }
    }
}

/// How the measurement information decays with distance (the authors' model):
/// `R⁻¹(d) = diag(range_peak·e^(−range_shape·d), bearing_peak·e^(−bearing_shape·d)) + 1e-4·I`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorModel<F> {
    /// pr, information of a range measurement at d = 0 (1/m²).
    pub range_peak: F,
    /// sr, decay rate of range information (1/m).
    pub range_shape: F,
    /// pb, information of a bearing measurement at d = 0 (1/rad²).
    pub bearing_peak: F,
    /// sb, decay rate of bearing information (1/m).
    pub bearing_shape: F,
}

impl<F: Real> Default for SensorModel<F> {
    fn default() -> Self {
        Self {
            range_peak: F::lit(defaults::SENSOR_PEAK),
            range_shape: F::lit(defaults::SENSOR_SHAPE),
            bearing_peak: F::lit(defaults::SENSOR_PEAK),
            bearing_shape: F::lit(defaults::SENSOR_SHAPE),
        }
    }
}

impl<F: Real> SensorModel<F> {
    /// The same model in another precision.
    pub fn cast<G: Real>(&self) -> SensorModel<G> {
        let c = |x: F| G::lit(x.to_f64());
        SensorModel {
            range_peak: c(self.range_peak),
            range_shape: c(self.range_shape),
            bearing_peak: c(self.bearing_peak),
            bearing_shape: c(self.bearing_shape),
        }
    }
}

/// The control-effort term of eq. 14a.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ControlCost<F> {
    /// The paper's `w2·‖u‖`, smoothed as `w2·√(‖u‖² + η²)` so it is differentiable at u = 0.
    Norm {
        /// η (m/s), default [`defaults::ETA`].
        eta: F,
    },
    /// `w2·‖u‖²`.
    Squared,
}

impl<F: Real> ControlCost<F> {
    /// The same term in another precision.
    pub fn cast<G: Real>(&self) -> ControlCost<G> {
        match *self {
            ControlCost::Norm { eta } => ControlCost::Norm {
                eta: G::lit(eta.to_f64()),
            },
            ControlCost::Squared => ControlCost::Squared,
        }
    }
}

/// How targets move between ticks, for the EKF prediction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MotionModel {
    /// State [x, y, vx, vy], x⁺ = x + dt·v.
    ConstantVelocity,
    /// Position random walk: the velocity states are not integrated.
    RandomWalk,
}

/// Which zone centre the chance constraints plan with (issue #13, [`crate::belief`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BeliefMode {
    /// The Config's prior N(μ, Σ) on every tick (the paper).
    #[default]
    Prior,
    /// The prior and, once attacks have informed it, the posterior too: each zone's constraint
    /// implies both ([`crate::risk`], "The posterior").
    Posterior,
}

/// How the planner treats a robot reported jammed (`link_ok = false` in its
/// [`crate::tick::RobotInput`]); [`crate::problem`], "A jammed robot".
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Jammed {
    /// Plan it as every other robot (the paper's).
    Ignore,
    /// Plan it as its failsafe moves it (standing still, or retreating), without its
    /// measurement, and pull its neighbours in so
    /// that its c* shrinks.
    Rescue,
}

/// How the planner treats a robot that came to rest; [`crate::problem`], "A parked robot".
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Parked {
    /// Plan it as every other robot (the paper's).
    Stay,
    /// Leash it to its nearest target's estimate at the distance it had when it came to rest.
    Pull,
}

/// An axis-aligned workspace box the robots' next positions must stay in (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Workspace<F> {
    /// Lower-left corner (m).
    pub min: Vector2<F>,
    /// Upper-right corner (m).
    pub max: Vector2<F>,
}

/// A target's initial estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetPrior<F> {
    /// [x, y, vx, vy] (m, m/s).
    pub mean: Vector4<F>,
    /// Covariance of the state, symmetric positive definite.
    pub cov: Matrix4<F>,
}

/// A sensing danger zone: a disc of radius r around a hostile sensor at N(μ, Σ) (Sec. II-A).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensingZone<F> {
    /// μ (m).
    pub mean: Vector2<F>,
    /// Σ (m²), symmetric positive definite.
    pub cov: Matrix2<F>,
    /// r (m), > 0.
    pub radius: F,
    /// ε₁ ∈ (0, 0.5): the allowed probability of being inside (eq. 1).
    pub eps: F,
}

/// A communication danger zone: a jammer at N(μ, Σ) (Sec. II-B).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommZone<F> {
    /// μ (m).
    pub mean: Vector2<F>,
    /// Σ (m²), symmetric positive definite.
    pub cov: Matrix2<F>,
    /// δ₂ > 0: the least signal-to-jamming ratio a/c (eq. 3).
    pub delta: F,
    /// ε₂ ∈ (0.5, 1): the required probability that a/c ≥ δ₂ (eq. 4).
    pub eps: F,
}

/// Solver stopping rule (see [`crate::solver`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverSettings<F> {
    /// KKT-residual tolerance; `None`: the default of the planner's scalar type
    /// ([`Real::default_tolerance`]: 1e-8 in f64, 1e-6 in f32). Whatever is set, the planner
    /// never works below [`Real::min_tolerance`].
    pub tolerance: Option<F>,
    /// Newton-iteration cap per tick (bounds the work).
    pub max_iterations: u16,
}

impl<F: Real> SolverSettings<F> {
    /// The tolerance the solver works to: the configured one or the type's default, never
    /// below the type's floor.
    pub fn effective_tolerance(&self) -> F {
        self.tolerance
            .unwrap_or_else(F::default_tolerance)
            .fmax_outlined(F::min_tolerance())
    }
}

impl<F: Real> Default for SolverSettings<F> {
    fn default() -> Self {
        Self {
            tolerance: None,
            max_iterations: defaults::MAX_ITERATIONS,
        }
    }
}

/// Everything the planner knows about the mission.
#[derive(Clone, Debug, PartialEq)]
pub struct Config<F> {
    /// Tick period (s).
    pub dt: F,
    /// The robots' speed and acceleration bounds and their standoff from targets.
    pub limits: RobotLimits<F>,
    /// Optional box for the robots' next positions.
    pub workspace: Option<Workspace<F>>,
    /// w1, weight of the trace.
    pub w_trace: F,
    /// w2, weight of the control effort.
    pub w_control: F,
    /// w3, weight of the velocity change `Σ_i ‖u_i − u⁻_i‖²` in the objective (s²/m², in the
    /// objective's units; `crate::problem`, "The smoothing terms"); 0 (the paper) for none.
    pub w_smooth: F,
    /// w4, weight of the reversal `Σ_i (−u_i·n_i)₊²`, n_i robot i's direction of travel
    /// (`crate::problem`, "The smoothing terms"); 0 (the paper) for none.
    pub w_reverse: F,
    /// The control-effort term of the objective (smoothed norm or squared norm).
    pub control: ControlCost<F>,
    /// The range–bearing sensor's information model.
    pub sensor: SensorModel<F>,
    /// How the targets move between ticks (the EKF prediction).
    pub motion: MotionModel,
    /// q: each EKF prediction adds q·dt·I to the target covariance (q·I for a one-off problem).
    pub process_noise: F,
    /// Robots in the team, 1..=MAX_ROBOTS.
    pub n_robots: usize,
    /// The targets' initial estimates, in target order.
    pub targets: Vec<TargetPrior<F>, MAX_TARGETS>,
    /// The sensing danger zones (eq. 11), in zone order.
    pub sensing_zones: Vec<SensingZone<F>, MAX_SENSING_ZONES>,
    /// The communication danger zones (eq. 13), in zone order.
    pub comm_zones: Vec<CommZone<F>, MAX_COMM_ZONES>,
    /// Robots closer than this at the current positions are neighbours (m).
    pub comm_range: F,
    /// d_min, least distance between two robots' next positions (m).
    pub min_separation: F,
    /// The solver's tolerance and iteration cap.
    pub solver: SolverSettings<F>,
    /// Whether the attacks inform the zones' belief ([`BeliefMode`]).
    pub belief: BeliefMode,
    /// How a robot reported jammed is planned.
    pub jammed: Jammed,
    /// How a robot that came to rest is planned.
    pub parked: Parked,
}

impl<F: Real> Config<F> {
    /// A configuration with the paper's defaults and no targets or zones: the per-axis box
    /// `|u_x|, |u_y| ≤ u_max` and no other robot limit ([`RobotLimits::paper`]).
    pub fn new(n_robots: usize, dt: F, u_max: F) -> Self {
        Self {
            dt,
            limits: RobotLimits::paper(u_max),
            workspace: None,
            w_trace: F::lit(defaults::W_TRACE),
            w_control: F::lit(defaults::W_CONTROL),
            w_smooth: F::zero(),
            w_reverse: F::zero(),
            control: ControlCost::Norm {
                eta: F::lit(defaults::ETA),
            },
            sensor: SensorModel::default(),
            motion: MotionModel::ConstantVelocity,
            process_noise: F::lit(defaults::PROCESS_NOISE),
            n_robots,
            targets: Vec::new(),
            sensing_zones: Vec::new(),
            comm_zones: Vec::new(),
            comm_range: F::lit(defaults::COMM_RANGE),
            min_separation: F::lit(defaults::MIN_SEPARATION),
            solver: SolverSettings::default(),
            belief: BeliefMode::Prior,
            jammed: Jammed::Ignore,
            parked: Parked::Stay,
        }
    }

    /// The same configuration in another scalar type (e.g. the host's f64 config for the
    /// MCU's f32 planner).
    pub fn cast<G: Real>(&self) -> Config<G> {
        let c = |x: F| G::lit(x.to_f64());
        let v2 = |v: &Vector2<F>| Vector2::new(c(v.x), c(v.y));
        let m2 = |m: &Matrix2<F>| m.map(c);
        Config {
            dt: c(self.dt),
            limits: RobotLimits {
                speed: match self.limits.speed {
                    SpeedLimit::Box(u) => SpeedLimit::Box(c(u)),
                    SpeedLimit::Norm(v) => SpeedLimit::Norm(c(v)),
                },
                accel: self.limits.accel.map(c),
                standoff: self.limits.standoff.map(|s| Standoff {
                    distance: c(s.distance),
                    eps: c(s.eps),
                }),
                failsafe: self.limits.failsafe,
            },
            workspace: self.workspace.map(|w| Workspace {
                min: v2(&w.min),
                max: v2(&w.max),
            }),
            w_trace: c(self.w_trace),
            w_control: c(self.w_control),
            w_smooth: c(self.w_smooth),
            w_reverse: c(self.w_reverse),
            control: self.control.cast(),
            sensor: self.sensor.cast(),
            motion: self.motion,
            process_noise: c(self.process_noise),
            n_robots: self.n_robots,
            targets: self
                .targets
                .iter()
                .map(|t| TargetPrior {
                    mean: t.mean.map(c),
                    cov: t.cov.map(c),
                })
                .collect(),
            sensing_zones: self
                .sensing_zones
                .iter()
                .map(|z| SensingZone {
                    mean: v2(&z.mean),
                    cov: m2(&z.cov),
                    radius: c(z.radius),
                    eps: c(z.eps),
                })
                .collect(),
            comm_zones: self
                .comm_zones
                .iter()
                .map(|z| CommZone {
                    mean: v2(&z.mean),
                    cov: m2(&z.cov),
                    delta: c(z.delta),
                    eps: c(z.eps),
                })
                .collect(),
            comm_range: c(self.comm_range),
            min_separation: c(self.min_separation),
            solver: SolverSettings {
                tolerance: self.solver.tolerance.map(c),
                max_iterations: self.solver.max_iterations,
            },
            belief: self.belief,
            jammed: self.jammed,
            parked: self.parked,
        }
    }

    /// Checks every field; the first failure is returned, naming the field.
    ///
    /// **One verdict for f32 and f64.** Every check judges the value rounded to f32 (the
    /// wire's precision; exact for an f32 planner and for a Config decoded from the wire), in
    /// f32 arithmetic, against bounds that are exact in f32 ([`bounds`]). So a `Config<f64>`
    /// and its `cast::<f32>()` always get the same verdict, and so do the f32 and f64 planners
    /// given the same wire bytes. (An f64 value judged this way may lie within half an f32 ulp
    /// past a bound; the bounds are sanity limits, far from any meaningful value.) The
    /// covariances must moreover be well conditioned ([`bounds::COV_CONDITION`]), so that one
    /// positive definite in f32 is positive definite in f64 too.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use bounds as B;
        use Field as Fd;
        let s = |x: F| x.to_single();
        positive(s(self.dt), B::DT_S, Fd::Dt)?;
        positive(s(self.limits.speed.per_axis()), B::SPEED_MPS, Fd::Speed)?;
        if let Some(a) = self.limits.accel {
            positive(s(a), B::ACCEL_MPS2, Fd::Accel)?;
        }
        if let Some(st) = self.limits.standoff {
            positive(s(st.distance), B::DISTANCE_M, Fd::Standoff)?;
            open_interval(s(st.eps), 0.0, 0.5, Fd::StandoffEps)?;
        }
        let after = self.limits.failsafe.after_ticks;
        if after == 0 {
            return Err(ConfigError::new(Fd::FailsafeAfter, Reason::NotPositive));
        }
        if after > B::FAILSAFE_AFTER_TICKS {
            return Err(ConfigError::new(Fd::FailsafeAfter, Reason::TooLarge));
        }
        if let Some(ws) = &self.workspace {
            for v in [ws.min.x, ws.min.y, ws.max.x, ws.max.y] {
                coordinate(s(v), B::POSITION_M, Fd::Workspace)?;
            }
            if s(ws.min.x) >= s(ws.max.x) || s(ws.min.y) >= s(ws.max.y) {
                return Err(ConfigError::new(Fd::Workspace, Reason::Empty));
            }
        }
        non_negative(s(self.w_trace), B::WEIGHT, Fd::WTrace)?;
        non_negative(s(self.w_control), B::WEIGHT, Fd::WControl)?;
        non_negative(s(self.w_smooth), B::WEIGHT, Fd::WSmooth)?;
        non_negative(s(self.w_reverse), B::WEIGHT, Fd::WReverse)?;
        if let ControlCost::Norm { eta } = self.control {
            positive(s(eta), B::ETA_MPS, Fd::ControlEta)?;
        }
        let sensor = &self.sensor;
        positive(s(sensor.range_peak), B::SENSOR_PEAK, Fd::SensorRangePeak)?;
        non_negative(s(sensor.range_shape), B::SENSOR_SHAPE, Fd::SensorRangeShape)?;
        positive(
            s(sensor.bearing_peak),
            B::SENSOR_PEAK,
            Fd::SensorBearingPeak,
        )?;
        non_negative(
            s(sensor.bearing_shape),
            B::SENSOR_SHAPE,
            Fd::SensorBearingShape,
        )?;
        non_negative(s(self.process_noise), B::PROCESS_NOISE, Fd::ProcessNoise)?;
        if self.n_robots == 0 {
            return Err(ConfigError::new(Fd::Robots, Reason::NotPositive));
        }
        check_count(self.n_robots, MAX_ROBOTS, Fd::Robots)?;
        for (i, t) in self.targets.iter().enumerate() {
            let f = Fd::TargetMean(index_u8(i));
            coordinate(s(t.mean[0]), B::POSITION_M, f)?;
            coordinate(s(t.mean[1]), B::POSITION_M, f)?;
            coordinate(s(t.mean[2]), B::TARGET_SPEED_MPS, f)?;
            coordinate(s(t.mean[3]), B::TARGET_SPEED_MPS, f)?;
            spd4(&t.cov.map(s), Fd::TargetCov(index_u8(i)))?;
        }
        for (i, z) in self.sensing_zones.iter().enumerate() {
            let i = index_u8(i);
            coordinate(s(z.mean.x), B::POSITION_M, Fd::SensingMean(i))?;
            coordinate(s(z.mean.y), B::POSITION_M, Fd::SensingMean(i))?;
            spd2(&z.cov.map(s), Fd::SensingCov(i))?;
            positive(s(z.radius), B::DISTANCE_M, Fd::SensingRadius(i))?;
            open_interval(s(z.eps), 0.0, 0.5, Fd::SensingEps(i))?;
        }
        for (i, z) in self.comm_zones.iter().enumerate() {
            let i = index_u8(i);
            coordinate(s(z.mean.x), B::POSITION_M, Fd::CommMean(i))?;
            coordinate(s(z.mean.y), B::POSITION_M, Fd::CommMean(i))?;
            spd2(&z.cov.map(s), Fd::CommCov(i))?;
            positive(s(z.delta), B::COMM_DELTA, Fd::CommDelta(i))?;
            open_interval(s(z.eps), 0.5, 1.0, Fd::CommEps(i))?;
        }
        non_negative(s(self.comm_range), B::RANGE_M, Fd::CommRange)?;
        non_negative(s(self.min_separation), B::DISTANCE_M, Fd::MinSeparation)?;
        if let Some(tol) = self.solver.tolerance {
            positive(s(tol), B::TOLERANCE, Fd::SolverTolerance)?;
        }
        let cap = self.solver.max_iterations;
        if cap == 0 {
            return Err(ConfigError::new(
                Fd::SolverMaxIterations,
                Reason::NotPositive,
            ));
        }
        if cap > B::MAX_ITERATIONS {
            return Err(ConfigError::new(Fd::SolverMaxIterations, Reason::TooLarge));
        }
        Ok(())
    }
}

/// The upper bounds of a Config's values, each with its reason. All are exact in f32 (integers
/// below 2²⁴ or simple fractions), so an f32 value compares with them the same way in f32 and
/// f64. A value above its bound is refused with [`Reason::TooLarge`], naming the field.
pub mod bounds {
    /// dt (s): a velocity command held for longer than a second (up to 32 m of blind travel at
    /// [`SPEED_MPS`]) is no longer closed-loop tracking (the paper's tick is 0.1 s); the work
    /// budget and the firmware's watchdog timeout (two of these) follow from it.
    pub const DT_S: f32 = 1.0;
    /// The speed bound (m/s): the wire's commands are i16 mm/s, which end at 32.767 m/s.
    pub const SPEED_MPS: f32 = 32.0;
    /// a_max (m/s²): 10 g, beyond any robot the planner flies.
    pub const ACCEL_MPS2: f32 = 100.0;
    /// A distance between a robot and something near it (m): the standoff d_s, a sensing
    /// zone's radius, d_min. A kilometre is far beyond one tick of motion at [`SPEED_MPS`]
    /// and the sensor's information (its decay makes a 1 km measurement worthless).
    pub const DISTANCE_M: f32 = 1_000.0;
    /// The neighbour range (m): 10 km, a long-range radio link.
    pub const RANGE_M: f32 = 10_000.0;
    /// A coordinate's magnitude (m): workspace corners, target and zone means. 10 km keeps
    /// f32's resolution at a millimetre (an ulp at 10⁴ is 0.98 mm), below the wire's cm.
    pub const POSITION_M: f32 = 10_000.0;
    /// A target's velocity component in its prior (m/s): 100 m/s, a fast car.
    pub const TARGET_SPEED_MPS: f32 = 100.0;
    /// A covariance entry (m², or (m/s)², m²/s for target priors): σ up to 1 km. Also keeps
    /// the entries' products (the determinant, the Cholesky pivots) far inside f32's range.
    pub const COV: f32 = 1.0e6;
    /// A covariance is refused as not positive definite unless its determinant (2×2) or each
    /// Cholesky pivot (4×4) exceeds 2⁻²⁰ ≈ 10⁻⁶ of its largest entry's square (its largest
    /// entry): a condition number up to about 10⁶, whose inverse still has digits in f32. The
    /// margin is 16 times f32's rounding of those products, so a covariance that passes in f32
    /// is positive definite in exact arithmetic too.
    pub const COV_CONDITION: f32 = 1.0 / 1_048_576.0;
    /// δ₂, the least signal-to-jamming ratio a/c (dimensionless): 1000, far beyond any
    /// link margin (60 dB of distance ratio).
    pub const COMM_DELTA: f32 = 1_000.0;
    /// η of the smoothed norm (m/s): smoothing wider than 1 m/s would flatten the control
    /// cost over the whole speed range.
    pub const ETA_MPS: f32 = 1.0;
    /// q, the EKF's process noise (m²/s): 10⁴, a random walk of 100 m in one second.
    pub const PROCESS_NOISE: f32 = 1.0e4;
    /// w1 and w2: 10⁶, six decades around the defaults (1, 0.1); only their ratio matters, and
    /// larger values only lose f32 digits in the objective.
    pub const WEIGHT: f32 = 1.0e6;
    /// The sensor's peak information (1/m², 1/rad²): 10⁶, a 1 mm (1 mrad) noise σ.
    pub const SENSOR_PEAK: f32 = 1.0e6;
    /// The sensor's information decay rate (1/m): 100, information gone within centimetres.
    pub const SENSOR_SHAPE: f32 = 100.0;
    /// The KKT tolerance: a residual of 1 is no convergence at all.
    pub const TOLERANCE: f32 = 1.0;
    /// `solver.max_iterations`: the iterations that fit the longest tick at full capacity.
    /// A Newton iteration at full capacity (16 robots, 8 targets, 4 + 4 zones) costs at most
    /// 1.28·10⁶ Cortex-M4F instructions as measured under QEMU (docs/PERFORMANCE.md, "The work
    /// budget": `qemu_budget`'s cold tick of 4 iterations, 6.39·10⁶ instructions, less the
    /// 1.29·10⁶ of a tick outside its iterations; the warm ticks' iterations cost 1.07·10⁶).
    /// The longest tick ([`DT_S`]) on the reference 168 MHz Cortex-M4F, at the solver's share
    /// of it (½), is 84·10⁶ instructions: 65 such iterations, rounded down to 64. The work
    /// budget (`crate::solver::WorkBudget`) stops every tick within its own period anyway; the
    /// cap keeps a Config from asking for iterations that no tick could run.
    pub const MAX_ITERATIONS: u16 = 64;
    /// `limits.failsafe_after` (ticks): 100, ten seconds at the paper's tick; a robot that
    /// waits longer before leaving a zone has no failsafe worth the name.
    pub const FAILSAFE_AFTER_TICKS: u8 = 100;
}

/// Returns `Err(OverCapacity)` naming `field` when `count > capacity`. Used by every decoder
/// that fills a [`Config`] from a list.
pub fn check_count(count: usize, capacity: usize, field: Field) -> Result<(), ConfigError> {
    if count > capacity {
        Err(ConfigError::new(field, Reason::OverCapacity))
    } else {
        Ok(())
    }
}

#[inline(never)]
fn finite(v: f32, field: Field) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::new(field, Reason::NotFinite))
    }
}

/// Finite and ≤ `max`. These checks are out of line (`inline(never)`, here and below): the
/// planner crate is compiled for speed (opt-level 2) and `Config::validate` calls them about 40
/// times, once per field; inline, they took 460 bytes more of the MCU's flash.
#[inline(never)]
fn at_most(v: f32, max: f32, field: Field) -> Result<(), ConfigError> {
    finite(v, field)?;
    if v <= max {
        Ok(())
    } else {
        Err(ConfigError::new(field, Reason::TooLarge))
    }
}

/// A coordinate: finite and |v| ≤ `max`.
#[inline(never)]
fn coordinate(v: f32, max: f32, field: Field) -> Result<(), ConfigError> {
    at_most(v.abs(), max, field)
}

#[inline(never)]
fn positive(v: f32, max: f32, field: Field) -> Result<(), ConfigError> {
    at_most(v, max, field)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(field, Reason::NotPositive))
    }
}

#[inline(never)]
fn non_negative(v: f32, max: f32, field: Field) -> Result<(), ConfigError> {
    at_most(v, max, field)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(field, Reason::Negative))
    }
}

#[inline(never)]
fn open_interval(v: f32, lo: f32, hi: f32, field: Field) -> Result<(), ConfigError> {
    finite(v, field)?;
    if v > lo && v < hi {
        Ok(())
    } else {
        Err(ConfigError::new(field, Reason::OutOfRange))
    }
}

/// Entries finite and within [`bounds::COV`], symmetric within a relative 1e-6 (room for f32
/// rounding on the wire), then positive definite with [`bounds::COV_CONDITION`]'s margin
/// (leading minor > 0 and determinant > the margin × the largest entry²).
fn spd2(m: &Matrix2<f32>, field: Field) -> Result<(), ConfigError> {
    let mut scale = 0.0f32;
    for v in m.iter() {
        coordinate(*v, bounds::COV, field)?;
        scale = scale.max(v.abs());
    }
    if (m[(0, 1)] - m[(1, 0)]).abs() > 1e-6 * scale {
        return Err(ConfigError::new(field, Reason::NotSymmetric));
    }
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    if m[(0, 0)] > 0.0 && det > bounds::COV_CONDITION * scale * scale {
        Ok(())
    } else {
        Err(ConfigError::new(field, Reason::NotPositiveDefinite))
    }
}

fn spd4(m: &Matrix4<f32>, field: Field) -> Result<(), ConfigError> {
    // On plain arrays and in loops, not with the matrix operations (`amax`, `m − mᵀ`,
    // `symmetric_part`: each unrolled over the 16 entries, 856 B of flash on the MCU).
    let a: [[f32; 4]; 4] = (*m).into();
    let mut scale = 0.0f32;
    for v in a.as_flattened() {
        coordinate(*v, bounds::COV, field)?;
        scale = scale.max(v.abs());
    }
    // The largest |m_rc − m_cr| (the entries are finite here), and the symmetric part.
    let mut asym = 0.0f32;
    let mut sym = a;
    for r in 0..4 {
        for c in 0..4 {
            asym = asym.max((a[r][c] - a[c][r]).abs());
            sym[r][c] = (a[r][c] + a[c][r]) * 0.5;
        }
    }
    if asym > 1e-6 * scale {
        return Err(ConfigError::new(field, Reason::NotSymmetric));
    }
    if positive_definite4(sym, bounds::COV_CONDITION * scale) {
        Ok(())
    } else {
        Err(ConfigError::new(field, Reason::NotPositiveDefinite))
    }
}

/// Whether the Cholesky factorisation of the symmetric `a` succeeds with every pivot (the
/// squared diagonal of the factor) > `floor`. (Not nalgebra's `cholesky()`: it links libm's
/// software square root into the f32 image.) In place, on a plain array: its indices are
/// checked at compile time, not with a panic path per entry as a matrix's are (flash).
fn positive_definite4(mut l: [[f32; 4]; 4], floor: f32) -> bool {
    for j in 0..4 {
        let mut d = l[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > floor) || !d.is_finite() {
            return false;
        }
        let ljj = d.root();
        l[j][j] = ljj;
        for i in j + 1..4 {
            let mut s = l[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / ljj;
        }
    }
    true
}

/// A configuration field, with the index of the list entry it belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// `dt`, the tick period.
    Dt,
    /// `limits.speed`, the speed bound (per axis or of the norm).
    Speed,
    /// `limits.accel`, a_max.
    Accel,
    /// `limits.standoff`, d_s.
    Standoff,
    /// `limits.standoff_eps`, ε_s.
    StandoffEps,
    /// `limits.failsafe_after`, the ticks without a command before a robot retreats.
    FailsafeAfter,
    /// `workspace`, the box for the next positions.
    Workspace,
    /// `w_trace`, the trace weight w1.
    WTrace,
    /// `w_control`, the control weight w2.
    WControl,
    /// `w_smooth`, the velocity-change weight w3.
    WSmooth,
    /// `w_reverse`, the reversal weight w4.
    WReverse,
    /// `eta`, the smoothing of the norm control cost.
    ControlEta,
    /// `sensor.range_peak`.
    SensorRangePeak,
    /// `sensor.range_shape`.
    SensorRangeShape,
    /// `sensor.bearing_peak`.
    SensorBearingPeak,
    /// `sensor.bearing_shape`.
    SensorBearingShape,
    /// `process_noise`, q.
    ProcessNoise,
    /// `robots`, the team size.
    Robots,
    /// `targets`, the list as a whole (its length).
    Targets,
    /// `targets[i].mean`.
    TargetMean(u8),
    /// `targets[i].cov`.
    TargetCov(u8),
    /// `sensing_zones`, the list as a whole (its length).
    SensingZones,
    /// `sensing_zones[i].mean`.
    SensingMean(u8),
    /// `sensing_zones[i].cov`.
    SensingCov(u8),
    /// `sensing_zones[i].radius`.
    SensingRadius(u8),
    /// `sensing_zones[i].eps`.
    SensingEps(u8),
    /// `comm_zones`, the list as a whole (its length).
    CommZones,
    /// `comm_zones[i].mean`.
    CommMean(u8),
    /// `comm_zones[i].cov`.
    CommCov(u8),
    /// `comm_zones[i].delta`.
    CommDelta(u8),
    /// `comm_zones[i].eps`.
    CommEps(u8),
    /// `comm_range`, the neighbour distance.
    CommRange,
    /// `min_separation`, d_min.
    MinSeparation,
    /// `solver.tolerance`, the KKT-residual tolerance.
    SolverTolerance,
    /// `solver.max_iterations`, the Newton-iteration cap.
    SolverMaxIterations,
}

impl Describe for Field {
    /// The field's path as written in a problem or scenario file.
    fn describe(&self, out: &mut dyn Sink) {
        use Field::*;
        let (name, index, rest) = match *self {
            Dt => ("dt", None, ""),
            Speed => ("limits.speed", None, ""),
            Accel => ("limits.accel", None, ""),
            Standoff => ("limits.standoff", None, ""),
            StandoffEps => ("limits.standoff_eps", None, ""),
            FailsafeAfter => ("limits.failsafe_after", None, ""),
            Workspace => ("workspace", None, ""),
            WTrace => ("w_trace", None, ""),
            WControl => ("w_control", None, ""),
            WSmooth => ("w_smooth", None, ""),
            WReverse => ("w_reverse", None, ""),
            ControlEta => ("eta", None, ""),
            SensorRangePeak => ("sensor.range_peak", None, ""),
            SensorRangeShape => ("sensor.range_shape", None, ""),
            SensorBearingPeak => ("sensor.bearing_peak", None, ""),
            SensorBearingShape => ("sensor.bearing_shape", None, ""),
            ProcessNoise => ("process_noise", None, ""),
            Robots => ("robots", None, ""),
            Targets => ("targets", None, ""),
            TargetMean(i) => ("targets", Some(i), ".mean"),
            TargetCov(i) => ("targets", Some(i), ".cov"),
            SensingZones => ("sensing_zones", None, ""),
            SensingMean(i) => ("sensing_zones", Some(i), ".mean"),
            SensingCov(i) => ("sensing_zones", Some(i), ".cov"),
            SensingRadius(i) => ("sensing_zones", Some(i), ".radius"),
            SensingEps(i) => ("sensing_zones", Some(i), ".eps"),
            CommZones => ("comm_zones", None, ""),
            CommMean(i) => ("comm_zones", Some(i), ".mean"),
            CommCov(i) => ("comm_zones", Some(i), ".cov"),
            CommDelta(i) => ("comm_zones", Some(i), ".delta"),
            CommEps(i) => ("comm_zones", Some(i), ".eps"),
            CommRange => ("comm_range", None, ""),
            MinSeparation => ("min_separation", None, ""),
            SolverTolerance => ("solver.tolerance", None, ""),
            SolverMaxIterations => ("solver.max_iterations", None, ""),
        };
        out.text(name);
        if let Some(i) = index {
            out.text("[");
            out.number(u32::from(i));
            out.text("]");
        }
        out.text(rest);
    }
}

/// Field ↔ its code (tag, list index), both from one list: a tag is the field's place in it.
/// ConfigError's code ([`Coded`]) carries it.
macro_rules! field_codes {
    ($($tag:literal $variant:ident $(($i:ident))?,)*) => {
        impl Field {
            /// The field's code: its tag and its list index (0 for a field of no list).
            pub fn code(self) -> (u8, u8) {
                match self {
                    $(Field::$variant $(($i))? => ($tag, field_codes!(@index $($i)?)),)*
                }
            }

            /// The field whose code is `(tag, index)`; `None` for no field's.
            pub fn from_code(tag: u8, index: u8) -> Option<Field> {
                match tag {
                    $($tag => field_codes!(@build index, $variant $(($i))?),)*
                    _ => None,
                }
            }
        }
    };
    (@index $i:ident) => { $i };
    (@index) => { 0 };
    (@build $index:ident, $variant:ident ($i:ident)) => { Some(Field::$variant($index)) };
    (@build $index:ident, $variant:ident) => { ($index == 0).then_some(Field::$variant) };
}

field_codes! {
    0 Dt,
    1 Speed,
    2 Accel,
    3 Standoff,
    4 StandoffEps,
    5 FailsafeAfter,
    6 Workspace,
    7 WTrace,
    8 WControl,
    9 WSmooth,
    10 WReverse,
    11 ControlEta,
    12 SensorRangePeak,
    13 SensorRangeShape,
    14 SensorBearingPeak,
    15 SensorBearingShape,
    16 ProcessNoise,
    17 Robots,
    18 Targets,
    19 TargetMean(i),
    20 TargetCov(i),
    21 SensingZones,
    22 SensingMean(i),
    23 SensingCov(i),
    24 SensingRadius(i),
    25 SensingEps(i),
    26 CommZones,
    27 CommMean(i),
    28 CommCov(i),
    29 CommDelta(i),
    30 CommEps(i),
    31 CommRange,
    32 MinSeparation,
    33 SolverTolerance,
    34 SolverMaxIterations,
}

impl Field {
    /// The field's upper bound ([`bounds`]; for a coordinate, of its magnitude), as the
    /// integer it is; 0 for a field without one.
    pub fn upper_bound(&self) -> u32 {
        use bounds as B;
        use Field::*;
        let b = match *self {
            Dt => B::DT_S,
            Speed => B::SPEED_MPS,
            Accel => B::ACCEL_MPS2,
            Standoff | SensingRadius(_) | MinSeparation => B::DISTANCE_M,
            CommRange => B::RANGE_M,
            Workspace | SensingMean(_) | CommMean(_) => B::POSITION_M,
            TargetCov(_) | SensingCov(_) | CommCov(_) => B::COV,
            CommDelta(_) => B::COMM_DELTA,
            ControlEta => B::ETA_MPS,
            ProcessNoise => B::PROCESS_NOISE,
            WTrace | WControl | WSmooth | WReverse => B::WEIGHT,
            SensorRangePeak | SensorBearingPeak => B::SENSOR_PEAK,
            SensorRangeShape | SensorBearingShape => B::SENSOR_SHAPE,
            SolverTolerance => B::TOLERANCE,
            SolverMaxIterations => return u32::from(B::MAX_ITERATIONS),
            FailsafeAfter => return u32::from(B::FAILSAFE_AFTER_TICKS),
            // A target's mean has two (position, velocity): the message names neither.
            TargetMean(_) | StandoffEps | Robots | Targets | SensingZones | SensingEps(_)
            | CommZones | CommEps(_) => 0.0,
        };
        #[allow(
            clippy::cast_possible_truncation,
            reason = "every bound is an integer below 2²⁴, exact in f32 and u32"
        )]
        let b = b as u32;
        b
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        describe::display(self, f)
    }
}

/// Why a field was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reason {
    /// A NaN or infinity.
    NotFinite,
    /// Zero or negative where the value must be > 0.
    NotPositive,
    /// Negative where the value must be ≥ 0.
    Negative,
    /// ε outside (0, 0.5) for sensing zones or (0.5, 1) for communication zones.
    OutOfRange,
    /// A covariance whose mirrored off-diagonal entries differ by more than 1e-6 of its
    /// largest entry.
    NotSymmetric,
    /// A covariance that is not positive definite.
    NotPositiveDefinite,
    /// More entries than the capacity (see [`crate::capacity`]).
    OverCapacity,
    /// A box with min ≥ max.
    Empty,
    /// Above the field's upper bound ([`bounds`]; for a coordinate, its magnitude).
    TooLarge,
}

impl Describe for Reason {
    fn describe(&self, out: &mut dyn Sink) {
        out.text(match self {
            Reason::NotFinite => "not finite",
            Reason::NotPositive => "must be > 0",
            Reason::Negative => "must be >= 0",
            Reason::OutOfRange => "out of range",
            Reason::NotSymmetric => "not symmetric",
            Reason::NotPositiveDefinite => "not positive definite",
            Reason::OverCapacity => "over capacity",
            Reason::Empty => "empty (min >= max)",
            Reason::TooLarge => "too large",
        })
    }
}

impl Reason {
    /// Every reason, in code order (a reason's code is its place here).
    pub const ALL: [Reason; 9] = [
        Reason::NotFinite,
        Reason::NotPositive,
        Reason::Negative,
        Reason::OutOfRange,
        Reason::NotSymmetric,
        Reason::NotPositiveDefinite,
        Reason::OverCapacity,
        Reason::Empty,
        Reason::TooLarge,
    ];
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        describe::display(self, f)
    }
}

/// A rejected configuration: which field, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// The rejected field.
    pub field: Field,
    /// Why it was rejected.
    pub reason: Reason,
}

impl ConfigError {
    /// The error for `field` with `reason`.
    pub const fn new(field: Field, reason: Reason) -> Self {
        Self { field, reason }
    }
}

impl Describe for ConfigError {
    fn describe(&self, out: &mut dyn Sink) {
        self.field.describe(out);
        out.text(": ");
        self.reason.describe(out);
        match (self.reason, self.field) {
            (Reason::OutOfRange, Field::SensingEps(_) | Field::StandoffEps) => {
                out.text(", need 0 < eps < 0.5")
            }
            (Reason::OutOfRange, Field::CommEps(_)) => out.text(", need 0.5 < eps < 1"),
            _ => {}
        }
    }
}

/// On the MCU a Nack carries this code, not the text (`planner::serve`, feature `nack-text`):
/// `[field tag, field index, reason]`.
impl Coded for ConfigError {
    const KIND: &'static str = "C";

    fn code(&self) -> [u32; 3] {
        let (tag, index) = self.field.code();
        [u32::from(tag), u32::from(index), self.reason as u32]
    }

    fn from_code([tag, index, reason]: [u32; 3]) -> Option<Self> {
        let field = Field::from_code(u8::try_from(tag).ok()?, u8::try_from(index).ok()?)?;
        let reason = *Reason::ALL.get(usize::try_from(reason).ok()?)?;
        Some(ConfigError::new(field, reason))
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        describe::display(self, f)
    }
}

impl core::error::Error for ConfigError {}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> Config<f64> {
        let mut c = Config::new(2, 0.1, 1.0);
        c.sensing_zones
            .push(SensingZone {
                mean: Vector2::new(1.0, 1.0),
                cov: Matrix2::new(0.1, 0.0, 0.0, 0.1),
                radius: 0.5,
                eps: 0.1,
            })
            .unwrap();
        c.comm_zones
            .push(CommZone {
                mean: Vector2::new(-1.0, 1.0),
                cov: Matrix2::new(0.1, 0.02, 0.02, 0.1),
                delta: 1.0,
                eps: 0.9,
            })
            .unwrap();
        c.targets
            .push(TargetPrior {
                mean: Vector4::zeros(),
                cov: Matrix4::identity(),
            })
            .unwrap();
        c
    }

    /// Every field and reason comes back from ConfigError's code, with the same text; the
    /// codes are dense (tags 0..35, reasons 0..9) and nothing else decodes.
    #[test]
    fn every_config_error_round_trips_through_its_code() {
        let mut fields = 0;
        for tag in 0..=255u8 {
            for index in [0u8, 3, 255] {
                let Some(field) = Field::from_code(tag, index) else {
                    continue;
                };
                assert_eq!(field.code(), (tag, index));
                fields += usize::from(index == 0);
                for (k, &reason) in Reason::ALL.iter().enumerate() {
                    assert_eq!(reason as usize, k);
                    let e = ConfigError::new(field, reason);
                    let mut code = describe::Text::<64>::new();
                    e.write_code(&mut code);
                    let back = ConfigError::parse_code(code.as_str());
                    assert_eq!(back, Some(e), "{}", code.as_str());
                    let (mut a, mut b) = (describe::Text::<96>::new(), describe::Text::<96>::new());
                    e.describe(&mut a);
                    back.unwrap().describe(&mut b);
                    assert_eq!(a, b);
                }
            }
            assert_eq!(Field::from_code(tag, 0).is_some(), tag < 35, "tag {tag}");
        }
        assert_eq!(fields, 35);
        assert_eq!(ConfigError::from_code([0, 0, 9]), None);
        assert_eq!(ConfigError::from_code([0, 1, 0]), None, "dt is no list");
    }

    #[test]
    fn base_config_is_valid() {
        assert_eq!(base().validate(), Ok(()));
    }

    #[test]
    fn each_bad_field_is_named() {
        type Case = (fn(&mut Config<f64>), Field, Reason);
        let cases: [Case; 14] = [
            (|c| c.dt = f64::NAN, Field::Dt, Reason::NotFinite),
            (
                |c| c.limits.speed = SpeedLimit::Box(0.0),
                Field::Speed,
                Reason::NotPositive,
            ),
            (
                |c| c.limits.speed = SpeedLimit::Norm(f64::INFINITY),
                Field::Speed,
                Reason::NotFinite,
            ),
            (
                |c| c.limits.accel = Some(-2.0),
                Field::Accel,
                Reason::NotPositive,
            ),
            (
                |c| {
                    c.limits.standoff = Some(Standoff {
                        distance: 0.5,
                        eps: 0.5,
                    })
                },
                Field::StandoffEps,
                Reason::OutOfRange,
            ),
            (
                |c| {
                    c.limits.standoff = Some(Standoff {
                        distance: 0.0,
                        eps: 0.05,
                    })
                },
                Field::Standoff,
                Reason::NotPositive,
            ),
            (
                |c| c.sensing_zones[0].cov = Matrix2::new(0.1, 0.2, 0.2, 0.1),
                Field::SensingCov(0),
                Reason::NotPositiveDefinite,
            ),
            (
                |c| c.sensing_zones[0].cov = Matrix2::new(0.1, 0.01, 0.0, 0.1),
                Field::SensingCov(0),
                Reason::NotSymmetric,
            ),
            (
                |c| c.sensing_zones[0].eps = 0.5,
                Field::SensingEps(0),
                Reason::OutOfRange,
            ),
            (
                |c| c.sensing_zones[0].radius = -1.0,
                Field::SensingRadius(0),
                Reason::NotPositive,
            ),
            (
                |c| c.comm_zones[0].eps = 0.5,
                Field::CommEps(0),
                Reason::OutOfRange,
            ),
            (
                |c| c.comm_zones[0].mean.x = f64::INFINITY,
                Field::CommMean(0),
                Reason::NotFinite,
            ),
            (
                |c| c.n_robots = MAX_ROBOTS + 1,
                Field::Robots,
                Reason::OverCapacity,
            ),
            (
                |c| c.targets[0].cov[(3, 3)] = -1.0,
                Field::TargetCov(0),
                Reason::NotPositiveDefinite,
            ),
        ];
        for (mutate, field, reason) in cases {
            let mut c = base();
            mutate(&mut c);
            assert_eq!(c.validate(), Err(ConfigError::new(field, reason)));
        }
    }

    #[test]
    fn error_message_names_the_field() {
        extern crate std;
        use std::string::ToString;
        let e = ConfigError::new(Field::SensingCov(1), Reason::NotPositiveDefinite);
        assert_eq!(e.to_string(), "sensing_zones[1].cov: not positive definite");
        let e = ConfigError::new(Field::CommEps(0), Reason::OutOfRange);
        assert_eq!(
            e.to_string(),
            "comm_zones[0].eps: out of range, need 0.5 < eps < 1"
        );
    }
}
