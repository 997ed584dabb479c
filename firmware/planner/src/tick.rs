//! The planner's state and its tick: inputs from the wire in, commands and telemetry out.
//!
//! One tick, in order:
//! 1. reject a stale or duplicate sequence number (the tick is not run);
//! 2. check every input entry: a robot position or a measurement that is not finite, names an
//!    unknown robot or target, or comes from a robot whose sensor is reported broken, is
//!    dropped and counted, and never reaches the EKF or the solver (a dropped position is
//!    replaced by the last known one);
//! 3. EKF ([`Estimator::step`]): predict every target to the input's time, then apply the
//!    accepted measurements;
//! 4. predict one period ahead and build the tick's [`Problem`]: the objective sees every
//!    robot, one whose sensor is damaged too (it plans to measure again once out of the disc);
//!    under `jammed = "rescue"` a robot reported jammed is planned moving as its failsafe
//!    moves it (standing still, or retreating) and its neighbours are pulled in ([`Problem::fix_jammed`]); under `parked = "pull"` a robot that
//!    came to rest is leashed to its nearest target ([`Problem::leash`]);
//! 5. solve, warm-started from the previous tick's commands; a Solved answer that misses a
//!    standoff's own bound (in recovery, [`Problem::keeps_standoff`]) is reported `Infeasible`;
//!    an infeasible tick's least violation is refined by rounds ([`crate::infeasible`]);
//! 6. report commands, status and traces; every zone's margin and probability bound at the
//!    planned positions is available from [`Planner::zone_reports`] until the next tick.
//!
//! The planner never reads world truth or a clock: time arrives in the input.

use heapless::Vec;
use nalgebra::Vector2;
use protocol::describe::{self, Coded, Describe, Sink};

#[cfg(feature = "belief")]
use crate::belief::ZoneBelief;
use crate::capacity::{
    gather, index_u8, MAX_COMM_ZONES, MAX_MEASUREMENTS, MAX_ROBOTS, MAX_SENSING_ZONES, MAX_TARGETS,
    MAX_VARS,
};
use crate::ekf::TargetFilter;
use crate::estimate::Estimator;
pub use crate::estimate::MeasurementInput;
use crate::infeasible;
#[cfg(feature = "belief")]
use crate::model::BeliefMode;
use crate::model::{Config, ConfigError, MotionModel};
use crate::problem::{guarded_distance, ConstraintId, ConstraintVisitor, Problem, TargetTerm};
#[cfg(feature = "rescue")]
use crate::rescue::RescueState;
use crate::risk::{RiskZone, ZoneSet};
use crate::solver::{Settings, Solver, Status, WorkBudget, REFERENCE_INSTRUCTIONS_PER_S};
use crate::{Kernel, Real};

/// Zones reported per robot: sensing zones first, then communication zones.
pub const MAX_ZONES: usize = MAX_SENSING_ZONES + MAX_COMM_ZONES;

/// One robot's state as reported by the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotInput<F> {
    /// Current position x_i (m).
    pub position: Vector2<F>,
    /// The velocity the robot has now (m/s): u⁻ of the acceleration bound. Zero after a stop.
    pub velocity: Vector2<F>,
    /// The robot's sensor works (it is not damaged). A damaged robot's measurements are
    /// rejected, but it still plans as if it will measure next tick (see [`Planner::tick`]).
    pub sensor_ok: bool,
    /// The robot's link worked last tick: false when it was jammed then. It is evidence for
    /// the zone belief ([`crate::belief`]), and under
    /// [`crate::model::Jammed::Rescue`] a robot reported jammed is planned as its failsafe moves it
    /// ([`Problem::fix_jammed`]).
    pub link_ok: bool,
}

/// What arrives each tick.
#[derive(Clone, Debug, PartialEq)]
pub struct TickInput<F> {
    /// Strictly increasing sequence number.
    pub seq: u32,
    /// Time of the measurements (s).
    pub time: F,
    /// One entry per robot, in the Config's robot order.
    pub robots: Vec<RobotInput<F>, MAX_ROBOTS>,
    /// The measurements taken since the last tick.
    pub measurements: Vec<MeasurementInput<F>, MAX_MEASUREMENTS>,
}

/// A zone's margin and guarantee for one robot's planned next position.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ZoneReport<F> {
    /// Constraint value (eq. 11 or 13; for eq. 13 the smallest over the neighbours, i.e. with
    /// c*); ≥ 0 means satisfied. A robot without neighbours has no eq. 13 constraint: its
    /// margin is reported with c* = 0.
    pub margin: F,
    /// The bound of Lemma 1 (eq. 8) on the probability of the attack at the planned position:
    /// inside the sensing disc, or a/c* < δ₂.
    pub probability_bound: F,
}

/// Why a tick produced a fallback instead of a plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TickStatus {
    /// The solver ran; its status.
    Planned(Status),
    /// The solver hit a non-finite computation: every robot is told to stop.
    SolverFault,
}

/// What the planner sends back.
#[derive(Clone, Debug, PartialEq)]
pub struct TickOutput<F> {
    /// The input's sequence number.
    pub seq: u32,
    /// [ux, uy] per robot (m/s): always finite and within bounds.
    pub commands: Vec<[F; 2], MAX_ROBOTS>,
    /// How the commands were obtained.
    pub status: TickStatus,
    /// Newton iterations of the solve (phase 1 + phase 2).
    pub iterations: u16,
    /// Work units of the solve, within [`Planner::tick_budget`] (`crate::solver`, "The work
    /// budget"); not sent on the wire.
    pub work: u32,
    /// f(u), eq. 14a.
    pub objective: F,
    /// KKT residual at the solver's last iterate.
    pub kkt_residual: F,
    /// Trace of each target's position covariance after this tick's update (m²).
    pub traces: Vec<F, MAX_TARGETS>,
    /// Input entries dropped in this tick (non-finite, unknown index, broken sensor).
    pub rejected_entries: u16,
}

/// Whether sequence number `seq` is newer than `last` in serial-number arithmetic (RFC 1982,
/// SERIAL_BITS = 32): it is ahead by 1 to 2³¹ − 1, counting across the wrap from 0xFFFFFFFF to
/// 0. So the counter wraps (protocol/SPEC.md §3): after 0xFFFFFFFF comes 0, which is newer.
pub const fn seq_is_newer(seq: u32, last: u32) -> bool {
    let ahead = seq.wrapping_sub(last);
    ahead != 0 && ahead < 1 << 31
}

/// A tick the planner refused to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TickError {
    /// The sequence number is not newer than the last one served ([`seq_is_newer`]).
    Stale {
        /// The input's sequence number.
        seq: u32,
        /// The last sequence number served.
        last: u32,
    },
    /// The input lists a different number of robots than the config.
    RobotCount {
        /// Robots in the input (a TickInput holds at most [`MAX_ROBOTS`]).
        got: u8,
        /// Robots in the Config.
        expected: u8,
    },
    /// The time is not finite or does not advance.
    Time,
    /// Robot `robot` has no valid position, now or before.
    NoPosition {
        /// The robot's index.
        robot: u8,
    },
}

impl Describe for TickError {
    fn describe(&self, out: &mut dyn Sink) {
        match *self {
            TickError::Stale { seq, last } => {
                out.text("seq ");
                out.number(seq);
                out.text(" is not newer than ");
                out.number(last);
            }
            TickError::RobotCount { got, expected } => {
                out.text("robots: got ");
                out.number(u32::from(got));
                out.text(", config has ");
                out.number(u32::from(expected));
            }
            TickError::Time => out.text("time: not finite or not increasing"),
            TickError::NoPosition { robot } => {
                out.text("robots[");
                out.number(u32::from(robot));
                out.text("].position: no valid position");
            }
        }
    }
}

/// On the MCU a Nack carries this code, not the text (`planner::serve`, feature `nack-text`).
impl Coded for TickError {
    const KIND: &'static str = "T";

    fn code(&self) -> [u32; 3] {
        match *self {
            TickError::Stale { seq, last } => [0, seq, last],
            TickError::RobotCount { got, expected } => [1, u32::from(got), u32::from(expected)],
            TickError::Time => [2, 0, 0],
            TickError::NoPosition { robot } => [3, u32::from(robot), 0],
        }
    }

    fn from_code([tag, a, b]: [u32; 3]) -> Option<Self> {
        let byte = |n: u32| u8::try_from(n).ok();
        Some(match (tag, a, b) {
            (0, seq, last) => TickError::Stale { seq, last },
            (1, got, expected) => TickError::RobotCount {
                got: byte(got)?,
                expected: byte(expected)?,
            },
            (2, 0, 0) => TickError::Time,
            (3, robot, 0) => TickError::NoPosition {
                robot: byte(robot)?,
            },
            _ => return None,
        })
    }
}

impl core::fmt::Display for TickError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        describe::display(self, f)
    }
}

impl core::error::Error for TickError {}

/// Counters over the planner's life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PlannerStats {
    /// Ticks run (past the entry checks).
    pub ticks: u32,
    /// Inputs refused as stale (sequence number not newer).
    pub stale_inputs: u32,
    /// Input entries dropped, summed over the ticks (see [`TickOutput::rejected_entries`]).
    pub rejected_entries: u32,
    /// Ticks whose solve hit a non-finite computation ([`TickStatus::SolverFault`]).
    pub solver_faults: u32,
    /// Work units of the last tick's solve ([`TickOutput::work`]).
    pub last_work: u32,
}

/// The planner: config, target filters, warm start, solver workspace.
pub struct Planner<F: Real> {
    config: Config<F>,
    /// The Config's zones as the constraints see them, built when the Config is applied.
    zones: ZoneSet<F>,
    /// The zones' attack-informed belief (read under [`BeliefMode::Posterior`] only).
    #[cfg(feature = "belief")]
    belief: ZoneBelief<F>,
    estimator: Estimator<F>,
    last_seq: Option<u32>,
    positions: [Option<Vector2<F>>; MAX_ROBOTS],
    warm: [F; MAX_VARS],
    solver: Solver<F>,
    stats: PlannerStats,
    /// The board's instruction rate, from which each tick's work budget follows.
    instructions_per_s: u32,
    /// The rescue's and the leash's memory ([`crate::rescue`]).
    #[cfg(feature = "rescue")]
    rescue: RescueState<F>,
    /// Plan without the constraint screening whatever the limits, as the MCU image (built
    /// without the feature `screening`) does: for the solve replay of the feature `trace`.
    #[cfg(feature = "trace")]
    pub without_screening: bool,
}

impl<F: Kernel> Planner<F> {
    /// A planner for a validated config.
    pub fn new(config: Config<F>) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self::from_parts(
            ZoneSet::of(&config),
            #[cfg(feature = "belief")]
            ZoneBelief::of(&config),
            Estimator::new(&config),
            config,
        ))
    }

    /// A planner of `config` with these zones, belief and estimator, everything else fresh
    /// (no tick seen, a cold solver, zero counters): [`Self::new`] and
    /// [`Self::placeholder`].
    #[inline(always)]
    fn from_parts(
        zones: ZoneSet<F>,
        #[cfg(feature = "belief")] belief: ZoneBelief<F>,
        estimator: Estimator<F>,
        config: Config<F>,
    ) -> Self {
        Self {
            zones,
            #[cfg(feature = "belief")]
            belief,
            estimator,
            config,
            last_seq: None,
            positions: [None; MAX_ROBOTS],
            warm: [F::zero(); MAX_VARS],
            solver: Solver::new(),
            stats: PlannerStats::default(),
            instructions_per_s: REFERENCE_INSTRUCTIONS_PER_S,
            #[cfg(feature = "rescue")]
            rescue: RescueState::default(),
            #[cfg(feature = "trace")]
            without_screening: false,
        }
    }

    /// A planner for [`Config::new`]`(1, 1, 1)` (no targets, no zones), not validated: the
    /// placeholder a server holds until its first Config (`serve::Server::new`), which
    /// [`Self::reconfigure_from`] replaces in place. Its parts are the empty ones that Config
    /// gives; built without [`Self::new`]'s validation and zone and filter set-up, it is a few
    /// stores and a clear of the workspace (on the MCU, `Server::new` was 788 B of flash).
    pub fn placeholder() -> Self {
        Self::from_parts(
            ZoneSet::empty(),
            #[cfg(feature = "belief")]
            ZoneBelief::empty(),
            Estimator::empty(),
            Config::new(1, F::one(), F::one()),
        )
    }

    /// Replaces the config (and restarts the filters, the warm start and the solver) if it is
    /// valid; otherwise keeps the previous one and returns the error. The counters are kept.
    ///
    /// Works in place: no second `Planner` is built, so on the MCU the Config path needs no
    /// stack for a copy of the solver's workspace (the Config path's stack:
    /// docs/PERFORMANCE.md, “Firmware under QEMU”).
    pub fn reconfigure(&mut self, config: &Config<F>) -> Result<(), ConfigError> {
        config.validate()?;
        self.config.clone_from(config);
        self.restart();
        Ok(())
    }

    /// [`Self::reconfigure`] with the Config taken from `config`, which is left holding the
    /// previous one (swapped, not copied: on the MCU the copy of a Config is 600 bytes of
    /// flash, and the swap needs no stack for a third Config). On an invalid Config nothing
    /// changes.
    pub fn reconfigure_from(&mut self, config: &mut Config<F>) -> Result<(), ConfigError> {
        config.validate()?;
        core::mem::swap(&mut self.config, config);
        self.restart();
        Ok(())
    }

    /// Restarts everything that depends on the Config for the one now in `self.config`.
    fn restart(&mut self) {
        // In place, not through a collected temporary (stack on the MCU's Config path).
        let config = &self.config;
        self.estimator.reset(config);
        self.zones.set(config);
        #[cfg(feature = "belief")]
        self.belief.reset(config);
        self.last_seq = None;
        self.positions = [None; MAX_ROBOTS];
        self.warm = [F::zero(); MAX_VARS];
        self.solver.reset();
        #[cfg(feature = "rescue")]
        {
            self.rescue = RescueState::default();
        }
    }

    /// Every robot's margin and probability bound for every zone at the last tick's commands
    /// (sensing zones first, then communication zones; empty before the first tick). Computed
    /// on demand: the MCU does not send them, and a tick should not pay for them.
    pub fn zone_reports(&self) -> Vec<[ZoneReport<F>; MAX_ZONES], MAX_ROBOTS> {
        let n = self.config.n_robots;
        let mut positions = [Vector2::zeros(); MAX_ROBOTS];
        for i in 0..n {
            match self.positions[i] {
                Some(p) => positions[i] = p,
                None => return Vec::new(),
            }
        }
        // The zones, neighbours and box depend only on the config and the positions.
        let problem = Problem::with_zones(
            &self.config,
            &self.zones,
            &positions[..n],
            0,
            core::iter::empty(),
        );
        zone_reports(&problem, &self.warm[..problem.n_vars()])
    }

    /// Sets the instruction rate of the board the planner runs on (instructions per second;
    /// default [`REFERENCE_INSTRUCTIONS_PER_S`]): each tick's solve gets the work budget
    /// [`WorkBudget::for_tick`] of the Config's dt at this rate, and stops with
    /// `BudgetExhausted` when it runs out. Kept across Configs.
    pub fn set_instruction_rate(&mut self, instructions_per_s: u32) {
        self.instructions_per_s = instructions_per_s;
    }

    /// The work budget of each tick under the Config in force ([`Self::set_instruction_rate`]).
    pub fn tick_budget(&self) -> WorkBudget {
        WorkBudget::for_tick(self.config.dt.to_single(), self.instructions_per_s)
    }

    /// The Config in force.
    pub fn config(&self) -> &Config<F> {
        &self.config
    }

    /// The targets' current estimates, in target order.
    pub fn filters(&self) -> &[TargetFilter<F>] {
        self.estimator.filters()
    }

    /// The zones' belief: the Config's priors, moved by the attacks under
    /// [`BeliefMode::Posterior`] ([`crate::belief`]).
    #[cfg(feature = "belief")]
    pub fn belief(&self) -> &ZoneBelief<F> {
        &self.belief
    }

    /// The counters so far.
    pub fn stats(&self) -> PlannerStats {
        self.stats
    }

    /// Runs one tick.
    ///
    /// 1. Entry checks: a stale sequence, a wrong robot count or a bad time refuse the tick;
    ///    non-finite positions and measurements are rejected and counted.
    /// 2. The EKF predicts every target to this tick's time and updates with the accepted
    ///    measurements. A robot whose `sensor_ok` is false has its measurements rejected.
    /// 3. The solver plans one period ahead (eq. 14), with every robot in the objective, a
    ///    damaged one too: it plans to measure again once it has left the disc.
    pub fn tick(&mut self, input: &TickInput<F>) -> Result<TickOutput<F>, TickError> {
        self.tick_from(
            input.seq,
            input.time,
            input.robots.iter().copied(),
            input.measurements.iter().copied(),
        )
    }

    /// [`Planner::tick`] on an input given by its parts, the robots and the measurements as
    /// iterators (each is gone through once, in order). The firmware converts the wire
    /// TickInput entry by entry this way, instead of building a [`TickInput`] on the stack first
    /// (its stack cost: docs/PERFORMANCE.md, “Firmware under QEMU”).
    pub fn tick_from(
        &mut self,
        seq: u32,
        time: F,
        robots: impl ExactSizeIterator<Item = RobotInput<F>>,
        measurements: impl Iterator<Item = MeasurementInput<F>>,
    ) -> Result<TickOutput<F>, TickError> {
        if let Some(last) = self.last_seq {
            if !seq_is_newer(seq, last) {
                self.stats.stale_inputs += 1;
                return Err(TickError::Stale { seq, last });
            }
        }
        let n = self.config.n_robots;
        if robots.len() != n {
            // Not saturated: `u8::try_from(..).unwrap_or(u8::MAX)` grows the firmware's tick
            // path for a case the wire cannot produce.
            #[allow(
                clippy::cast_possible_truncation,
                reason = "a TickInput holds at most MAX_ROBOTS ≤ 255 robots (its Vec's capacity), \
                          and so does every caller's iterator"
            )]
            let got = robots.len() as u8;
            return Err(TickError::RobotCount {
                got,
                expected: index_u8(n),
            });
        }
        if !self.estimator.accepts(time) {
            return Err(TickError::Time);
        }
        // Entry checks: positions.
        let mut rejected = 0u16;
        let mut positions = [Vector2::zeros(); MAX_ROBOTS];
        let mut velocities = [Vector2::zeros(); MAX_ROBOTS];
        let mut sensing_mask = 0u32;
        let mut link_mask = 0u32;
        for (i, r) in robots.enumerate() {
            let pos = if r.position.iter().all(|v| v.finite()) {
                Some(r.position)
            } else {
                rejected += 1;
                self.positions[i]
            };
            // A velocity that is not finite is dropped and counted; the robot is planned as
            // if at rest (the acceleration bound's centre then is 0).
            if r.velocity.iter().all(|v| v.finite()) {
                velocities[i] = r.velocity;
            } else {
                rejected += 1;
            }
            positions[i] = pos.ok_or(TickError::NoPosition { robot: index_u8(i) })?;
            if r.sensor_ok {
                sensing_mask |= 1 << i;
            }
            if r.link_ok {
                link_mask |= 1 << i;
            }
        }
        // The tick is accepted from here on.
        self.last_seq = Some(seq);
        #[cfg(feature = "belief")]
        if self.config.belief == BeliefMode::Posterior {
            self.inform(&positions[..n], sensing_mask, link_mask);
        }
        // The robots reported jammed: every robot of the team whose link did not work.
        let jammed_mask = !link_mask & ((1u32 << n) - 1);
        for i in 0..n {
            self.positions[i] = Some(positions[i]);
        }
        // The EKF: predict to the input's time, apply the accepted measurements.
        rejected += self.estimator.step(
            &self.config,
            time,
            &positions[..n],
            sensing_mask,
            measurements,
        );
        let (period, motion, q) = (
            self.config.dt,
            self.config.motion,
            self.config.process_noise,
        );
        let filters = self.estimator.filters();
        self.stats.rejected_entries += rejected as u32;
        self.stats.ticks += 1;

        // Plan one period ahead: each target's term from its filter's prediction, built into
        // the problem as it is made (`Problem::with_zones`).
        let terms = filters.iter().filter_map(|f| {
            let ahead = f.predicted(period, period, motion, q);
            let t = TargetTerm::new(ahead.position(), ahead.position_cov())?;
            // The velocity, for the braking-aware standoff: the constant-velocity model's
            // (a random walk has none).
            Some(if motion == MotionModel::ConstantVelocity {
                t.with_velocity(
                    Vector2::new(ahead.mean[2], ahead.mean[3]),
                    ahead.cov[(2, 2)] + ahead.cov[(3, 3)],
                )
            } else {
                t
            })
        });
        // Every robot plans as if it will measure next tick, a damaged one too. A sensor is
        // damaged while its robot is inside a sensing disc. A damaged robot left out of the
        // objective has no reason to move, so it stays parked inside, blind (seen in the
        // fig2-aniso sweep: 3 of 200 seeds with a mean trace of 10 to 15 m²). Planning to
        // measure moves it on with its target and out of the disc.
        let all_sense = (1u32 << n) - 1;
        let mut problem =
            Problem::with_zones(&self.config, &self.zones, &positions[..n], all_sense, terms);
        problem.set_velocities(&velocities[..n]);
        #[cfg(feature = "rescue")]
        self.rescue.apply(
            &self.config,
            &mut problem,
            &positions[..n],
            &velocities[..n],
            jammed_mask,
        );
        #[cfg(not(feature = "rescue"))]
        let _ = jammed_mask;
        #[cfg_attr(not(feature = "trace"), allow(unused_mut))]
        let mut settings = Settings {
            tolerance: self.config.solver.effective_tolerance(),
            max_iterations: self.config.solver.max_iterations,
            work_budget: self.tick_budget(),
            screening: !self.config.limits.is_paper(),
            fast_warm: !self.config.limits.is_paper(),
            // The floor rules under every formulation in f32 (the MCU), and in f64 under every
            // limits but the paper's, whose f64 path the experiments reproduce.
            floor_rules: !self.config.limits.is_paper() || crate::solver::coarse::<F>(),
            ..Settings::default()
        };
        #[cfg(feature = "trace")]
        if self.without_screening {
            settings.screening = false;
        }
        let nv = problem.n_vars();
        let mut out = TickOutput {
            seq,
            commands: Vec::new(),
            status: TickStatus::SolverFault,
            iterations: 0,
            work: 0,
            objective: F::zero(),
            kkt_residual: F::zero(),
            traces: gather(filters.iter().map(|f| f.position_trace())),
            rejected_entries: rejected,
        };
        let solved = F::solve_warm(&mut self.solver, &problem, &self.warm[..nv], &settings);
        let solved = match solved {
            // Not under the paper's limits: its formulation keeps phase 1's answer.
            Ok(sol) if sol.status == Status::Infeasible && !self.config.limits.is_paper() => Ok(
                infeasible::refine(&mut self.solver, &mut problem, sol, &settings),
            ),
            other => other,
        };
        let commands = match solved {
            Ok(sol) => {
                out.status =
                    TickStatus::Planned(reported_status(&problem, sol.status, &sol.commands[..nv]));
                out.iterations = sol.iterations;
                out.work = sol.work;
                self.stats.last_work = sol.work;
                out.objective = sol.objective;
                out.kkt_residual = sol.kkt_residual;
                sol.commands
            }
            Err(_) => {
                self.stats.solver_faults += 1;
                // Stop: zero projected into the box (the box always contains a point).
                let mut c = [F::zero(); MAX_VARS];
                problem.project_command(&mut c[..nv]);
                c
            }
        };
        self.warm = commands;
        for i in 0..n {
            let _ = out.commands.push([commands[2 * i], commands[2 * i + 1]]);
        }
        Ok(out)
    }
}

#[cfg(feature = "belief")]
impl<F: Kernel> Planner<F> {
    /// Conditions the zone belief on this tick's attack reports and hands the posteriors to
    /// the constraints ([`ZoneSet::inform`]). Out of line: the paper's formulation never runs
    /// it.
    #[inline(never)]
    fn inform(&mut self, now: &[Vector2<F>], sensor_ok: u32, link_ok: u32) {
        let mut before = [Vector2::zeros(); MAX_ROBOTS];
        let mut known = true;
        for (b, p) in before.iter_mut().zip(self.positions.iter()).take(now.len()) {
            match p {
                Some(p) => *b = *p,
                None => known = false,
            }
        }
        let before = known.then_some(&before[..now.len()]);
        self.belief
            .observe(&self.config, now, before, sensor_ok, link_ok);
        self.zones.inform(&self.belief);
    }
}

/// The status a planner reports for the solver's answer `u` to `problem`: the solver's own,
/// except that a Solved answer which misses a standoff's own bound ([`Problem::keeps_standoff`]:
/// the braking-aware standoff's recovery floor below d_s) is `Infeasible`, the command being
/// the recovery path rather than a solution of eq. 11's bound; and so is one that leaves a
/// jammed robot's eq. 13 unmet ([`Problem::keeps_jammed_links`], `jammed = "rescue"`). The
/// tick and `host solve` both report through it.
pub fn reported_status<F: Real>(problem: &Problem<F>, status: Status, u: &[F]) -> Status {
    if status == Status::Solved && !(problem.keeps_standoff(u) && problem.keeps_jammed_links(u)) {
        Status::Infeasible
    } else {
        status
    }
}

/// Every robot's margin and probability bound for every zone, at the commands `u`.
///
/// The sensing zones' rows come from the constraint enumeration ([`Problem::visit_constraints`]);
/// a communication zone's row needs c*, the farthest neighbour at the planned positions, which
/// the same enumeration gives as the largest guarded distance over the robot's eq. 13
/// constraints. A robot without neighbours has no eq. 13 constraint: its comm rows use c* = 0.
pub fn zone_reports<F: Real>(
    p: &Problem<F>,
    u: &[F],
) -> Vec<[ZoneReport<F>; MAX_ZONES], MAX_ROBOTS> {
    /// Sensing rows and c* per robot.
    struct Reports<'p, F> {
        rows: [[ZoneReport<F>; MAX_ZONES]; MAX_ROBOTS],
        c_star: [F; MAX_ROBOTS],
        ys: [Vector2<F>; MAX_ROBOTS],
        /// The zones themselves: the visited ones carry the barrier form's grown radius.
        sensing: &'p [RiskZone<F>],
    }
    impl<F: Real> ConstraintVisitor<F> for Reports<'_, F> {
        type Term = ();
        fn term(&mut self, _: &RiskZone<F>, _: &Vector2<F>) {}
        fn sensing(&mut self, id: ConstraintId, i: usize, _: &RiskZone<F>, _: &()) {
            if let ConstraintId::Sensing { zone, .. } = id {
                let z = &self.sensing[usize::from(zone)];
                let y = self.ys[i];
                self.rows[i][usize::from(zone)] = ZoneReport {
                    margin: z.term(&y) - z.radius,
                    probability_bound: z.probability_bound(&y, z.radius),
                };
            }
        }
        fn comm(
            &mut self,
            _: ConstraintId,
            i: usize,
            _: usize,
            _: &RiskZone<F>,
            _: F,
            _: &(),
            w: Vector2<F>,
        ) {
            self.c_star[i] = self.c_star[i].fmax_outlined(guarded_distance(&w));
        }
        fn disc(&mut self, _: ConstraintId, _: usize, _: Vector2<F>, _: F) {}
        fn separation(&mut self, _: ConstraintId, _: usize, _: usize, _: Vector2<F>) {}
    }
    let ys = p.next_positions(u);
    let mut r = Reports {
        rows: [[ZoneReport::default(); MAX_ZONES]; MAX_ROBOTS],
        c_star: [F::zero(); MAX_ROBOTS],
        ys,
        sensing: &p.sensing,
    };
    p.visit_constraints(&ys, &mut r);
    let mut out = Vec::new();
    for i in 0..p.n_robots {
        let y = ys[i];
        let mut row = r.rows[i];
        for (k, z) in p.comm.iter().enumerate() {
            let b = z.delta * r.c_star[i];
            row[p.sensing.len() + k] = ZoneReport {
                margin: z.term(&y) - b,
                probability_bound: z.probability_bound(&y, b),
            };
        }
        let _ = out.push(row);
    }
    out
}
