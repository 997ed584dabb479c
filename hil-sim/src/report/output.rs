//! A run's output files: `summary.json`, `ticks.csv`, `targets.csv`, `events.csv`,
//! `trajectories.png`, `trace.png`, `run.mcap`. Every format is documented in README.md
//! ("vigil sil"). They are written as the run goes by [`crate::report::stream::RunWriter`];
//! the summary's figures come from [`SummaryAcc`], tick by tick.

use std::collections::BTreeMap;
use std::io;
use std::path::Path;

use nalgebra::Vector2;
use serde::Serialize;

use crate::link::fault::FaultCounts;
use crate::link::LinkKind;
use crate::report::count_u32;
use crate::report::motion::{MotionAcc, MotionLimits, MotionSummary};
use crate::report::run_risk::{RunRisk, RunRiskCounter};
use crate::scenario::Scenario;
use crate::session::pace::PacingSummary;
use crate::session::{Answer, Event, RunLog, RunStart, TickRecord};
use crate::stats::{LastHalfMean, Mean, Quantiles};

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Ticks run.
    pub ticks: u32,
    /// The run was stopped early by Ctrl-C (SIGINT), at a tick boundary: the figures are
    /// those of the ticks that ran.
    pub interrupted: bool,
    /// Tick period (s).
    pub dt_s: f64,
    /// `pty`, `inproc`, `qemu` or `serial`.
    pub link: String,
    /// `risk-aware`, `risk-neutral` or `worst-case` (`--planner`).
    pub planner: String,
    /// The planner's optional features, as its HelloAck announced them (the MCU images are
    /// built without some: docs/PERFORMANCE.md).
    pub planner_features: FeaturesSummary,
    /// The Config's fields that asked for a feature the planner lacks and were sent as what it
    /// plans instead (`--allow-missing-features`: field, asked, planned, feature); empty when
    /// the robots were planned as the scenario asks.
    pub planned_without: Vec<crate::session::features::Missing>,
    /// Wall time of the tick loop (s).
    pub wall_s: f64,
    /// Ticks per second of wall time.
    pub ticks_per_s: f64,
    /// Simulated time over wall time.
    pub speed_vs_real_time: f64,
    /// Mean of the planner's trace over all ticks and targets (m²).
    pub mean_trace: f64,
    /// Maximum of the planner's trace (m²).
    pub max_trace: f64,
    /// Mean trace over the first ten ticks (m²).
    pub mean_trace_first_10: f64,
    /// Mean trace over the last half of the run (m²).
    pub mean_trace_last_half: f64,
    /// The estimate against the truth: is the trace the tracking error?
    pub tracking: TrackingSummary,
    /// How the robots moved: turns, accelerations, distances to the targets, path lengths,
    /// time at the limits ([`MotionSummary`]).
    pub motion: MotionSummary,
    /// Per robot.
    pub robots: Vec<RobotSummary>,
    /// The zones: what the planner knew (mean) and the truth.
    pub zones: ZonesSummary,
    /// The exact risk of the planned moves (`ticks.csv`'s `p_sensing_*` and `p_jam_*`).
    pub exact_risk: RiskSummary,
    /// Solver statistics over the ticks that got a TickOutput.
    pub solver: SolverSummary,
    /// The planner's tick cost from telemetry (µs on the host, cycles on an MCU).
    pub tick_cost: Percentiles,
    /// Emulated instructions per tick on the `qemu` link (nearest-rank median of
    /// [`instructions`]); `null` on other links.
    pub instructions_p50: Option<u64>,
    /// The most emulated instructions of a tick on the `qemu` link; `null` on other links.
    pub instructions_max: Option<u64>,
    /// Host-side round trip of a tick, TickInput sent to TickOutput received (µs).
    pub round_trip_us: Percentiles,
    /// Link counters.
    pub link_counters: LinkCounters,
    /// Times the planner was restarted after its link closed.
    pub planner_restarts: u32,
    /// Times the session was set up again (Hello and the Config) after the planner refused
    /// `RESYNC_AFTER` ticks in a row.
    pub session_resyncs: u32,
    /// A paced run's rate (`--realtime`): deadline misses, start lateness, period jitter;
    /// `null` unpaced.
    pub pacing: Option<PacingSummary>,
    /// Faults injected on the link (`--faults`), both directions together and per direction.
    pub faults: FaultSummary,
    /// Events by kind (`events.csv`).
    pub events: BTreeMap<String, u32>,
    /// Run-level risk: attacked and jammed shares, the chance of being jammed again on the next
    /// tick, the longest jammed spell ([`crate::report::run_risk`]).
    pub run_risk: RunRisk,
}

/// [`protocol::Features`] in `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FeaturesSummary {
    /// The attack-informed zone belief.
    pub belief: bool,
    /// The jammed robot's rescue and the parked robot's leash.
    pub rescue: bool,
    /// The safe constraint screening.
    pub screening: bool,
}

impl From<protocol::Features> for FeaturesSummary {
    fn from(f: protocol::Features) -> Self {
        FeaturesSummary {
            belief: f.belief,
            rescue: f.rescue,
            screening: f.screening,
        }
    }
}

/// One robot's figures.
#[derive(Debug, Clone, Serialize)]
pub struct RobotSummary {
    /// Index.
    pub robot: usize,
    /// Per sensing zone: min over ticks of (distance to the true centre − radius) (m);
    /// negative means the robot was inside.
    pub min_clearance_sensing_disc_m: Vec<f64>,
    /// Per sensing zone: min distance to the zone's mean μ (m).
    pub min_clearance_sensing_mean_m: Vec<f64>,
    /// Per comm zone: min over ticks of (distance to the true jammer − δ2·c*) (m); negative
    /// means jammed. The jamming disc's radius δ2·c* moves with the neighbours.
    pub min_clearance_comm_disc_m: Vec<f64>,
    /// Per comm zone: min distance to the jammer's mean μ (m).
    pub min_clearance_comm_mean_m: Vec<f64>,
    /// Ticks inside a true sensing disc (sensor attacked).
    pub ticks_attacked: u32,
    /// Ticks the sensor was reported broken (attacked, or recovering).
    pub ticks_sensor_down: u32,
    /// Ticks jammed (command and measurements lost).
    pub ticks_jammed: u32,
    /// Ticks the robot applied the failsafe stop (jammed, no answer, Nack).
    pub ticks_failsafe: u32,
}

/// Zones, known and true.
#[derive(Debug, Clone, Serialize)]
pub struct ZonesSummary {
    /// Sensing zones.
    pub sensing: Vec<ZoneSummary>,
    /// Communication zones.
    pub comm: Vec<ZoneSummary>,
}

/// One zone.
#[derive(Debug, Clone, Serialize)]
pub struct ZoneSummary {
    /// μ (m).
    pub mean: [f64; 2],
    /// The centre drawn for this run (m).
    pub true_centre: [f64; 2],
    /// Radius (m) for a sensing zone, δ2 for a comm zone.
    pub size: f64,
}

/// The exact risk per zone, over every tick and robot.
#[derive(Debug, Clone, Serialize)]
pub struct RiskSummary {
    /// Per sensing zone: P(inside), bounded by ε₁.
    pub sensing: Vec<ZoneRisk>,
    /// Per comm zone: P(jammed), bounded by 1 − ε₂.
    pub comm: Vec<ZoneRisk>,
    /// With a standoff: P(‖y − x_target‖ ≤ d_s) under the filter's predicted Gaussian, the
    /// largest over the targets, bounded by ε_s; `null` without one.
    pub standoff: Option<ZoneRisk>,
}

/// One zone's exact risk.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ZoneRisk {
    /// The bound the paper guarantees: ε₁, or 1 − ε₂.
    pub bound: f64,
    /// The largest exact risk over every tick and robot.
    pub max: f64,
    /// The largest over the ticks the solver reported Solved (the guarantee's scope).
    pub max_solved: f64,
    /// Robot-ticks whose exact risk exceeds the bound, whatever the status.
    pub robot_ticks_over_bound: u32,
}

/// A [`ZoneRisk`] tick by tick.
#[derive(Debug, Clone, Copy)]
struct ZoneRiskAcc {
    bound: f64,
    max: f64,
    max_solved: f64,
    over: u32,
}

impl ZoneRiskAcc {
    fn new(bound: f64) -> Self {
        ZoneRiskAcc {
            bound,
            max: 0.0,
            max_solved: 0.0,
            over: 0,
        }
    }

    fn push(&mut self, p: f64, solved: bool) {
        self.max = self.max.max(p);
        if solved {
            self.max_solved = self.max_solved.max(p);
        }
        self.over += u32::from(p > self.bound);
    }

    fn finish(&self) -> ZoneRisk {
        ZoneRisk {
            bound: self.bound,
            max: self.max,
            max_solved: self.max_solved,
            robot_ticks_over_bound: self.over,
        }
    }
}

/// Solver figures.
#[derive(Debug, Clone, Serialize)]
pub struct SolverSummary {
    /// Ticks per answer: solved, iteration_limit, infeasible, …, nack, no_reply.
    pub status: BTreeMap<String, u32>,
    /// Median iterations.
    pub iterations_p50: f64,
    /// 99th percentile of iterations.
    pub iterations_p99: f64,
}

/// Two percentiles (nearest rank).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
}

/// Faults injected on the link.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FaultSummary {
    /// Frames dropped, both directions (outage included).
    pub dropped: u64,
    /// Frame copies corrupted, both directions.
    pub corrupted: u64,
    /// Frames duplicated, both directions.
    pub duplicated: u64,
    /// Frames delayed, both directions.
    pub delayed: u64,
    /// On frames from the host to the planner.
    pub to_planner: FaultCounts,
    /// On frames from the planner to the host.
    pub to_host: FaultCounts,
}

/// Link counters.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct LinkCounters {
    /// Frames the host sent.
    pub frames_sent: u64,
    /// Frames the host received that passed every check.
    pub frames_received: u64,
    /// Frames the host's decoder rejected for a CRC mismatch.
    pub crc_errors: u32,
    /// Every frame the host's decoder rejected (CRC, malformed, oversize, version, kind,
    /// authentication, replay).
    pub decode_errors: u32,
    /// How the link's frames are authenticated (protocol/SPEC.md §4.1): `"hmac-sha256-64"`
    /// under a team key, `"insecure"` under the documented all-zero key (`--insecure`).
    pub link_auth: &'static str,
    /// CRC-valid frames the host dropped because their tag did not verify (forged, reflected,
    /// another session's). The planner's own drops are not reported over the link.
    pub auth_failed: u32,
    /// Authentic frames the host dropped as replays (a counter seen before, or a HelloAck
    /// answering an earlier Hello attempt).
    pub replayed: u32,
    /// Ticks without an answer within the timeout.
    pub timeouts: u32,
    /// Replies dropped because they answered an older frame.
    pub stale_replies: u32,
}

/// The emulated instructions of a tick: on the `qemu` link the telemetry cost (SysTick counts)
/// × [`qemu_link::INSTRUCTIONS_PER_COST_COUNT`] (40 under `-icount shift=0`). `None` on every
/// other link (there the cost is µs of host time or a board's cycles, not instructions) and for
/// a tick without a TickOutput.
pub fn instructions(link: LinkKind, t: &TickRecord) -> Option<u64> {
    (link == LinkKind::Qemu && matches!(t.answer, Answer::Planned(_)))
        .then(|| u64::from(t.cost) * qemu_link::INSTRUCTIONS_PER_COST_COUNT)
}

/// The planner's estimate (the host mirror's, see `targets.csv`) against the true target
/// positions, over the target-ticks with a trace from tick [`TRACKING_FROM_TICK`] on (from 0 in
/// a shorter run): the prior's transient is left out.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct TrackingSummary {
    /// The first tick counted.
    pub from_tick: u32,
    /// Target-ticks counted.
    pub target_ticks: u32,
    /// Root mean squared position error ‖x̂ − x‖ (m).
    pub rmse_m: f64,
    /// Mean squared error over mean trace: about 1 for a consistent filter, > 1 when the
    /// filter believes itself better than it is.
    pub mse_over_trace: f64,
    /// The share of target-ticks with e² > 9.21·trace (χ²₂'s 99 % point, the trace standing
    /// for the covariance): about 1 % or less for a consistent filter.
    pub share_beyond_99: f64,
}

/// The tick from which [`TrackingSummary`] counts, in runs longer than it.
pub const TRACKING_FROM_TICK: usize = 20;

impl TrackingSummary {
    /// The figures of a run's target records.
    pub fn of(log: &RunLog) -> TrackingSummary {
        let mut acc = TrackingAcc::default();
        log.ticks.iter().for_each(|t| acc.push(t));
        acc.finish()
    }
}

/// The sums of a [`TrackingSummary`] from one tick on.
#[derive(Debug, Clone, Copy, Default)]
struct TrackingSums {
    n: u32,
    e2_sum: f64,
    trace_sum: f64,
    beyond: u32,
}

impl TrackingSums {
    fn push(&mut self, t: &TickRecord) {
        for g in t.targets.iter().filter(|g| g.trace.is_finite()) {
            let e2 = (g.estimate - g.truth).norm_squared();
            self.n += 1;
            self.e2_sum += e2;
            self.trace_sum += g.trace;
            if e2 > CHI2_2_99 * g.trace {
                self.beyond += 1;
            }
        }
    }
}

/// [`TrackingSummary`] tick by tick: the sums from tick 0 and from [`TRACKING_FROM_TICK`],
/// the one that applies chosen at the end.
#[derive(Debug, Clone, Copy, Default)]
pub struct TrackingAcc {
    ticks: usize,
    from_0: TrackingSums,
    from_20: TrackingSums,
}

impl TrackingAcc {
    /// Adds a tick.
    pub fn push(&mut self, t: &TickRecord) {
        self.from_0.push(t);
        if self.ticks >= TRACKING_FROM_TICK {
            self.from_20.push(t);
        }
        self.ticks += 1;
    }

    /// The figures of the ticks pushed so far.
    pub fn finish(&self) -> TrackingSummary {
        let (from, sums) = if self.ticks > TRACKING_FROM_TICK {
            (TRACKING_FROM_TICK, self.from_20)
        } else {
            (0, self.from_0)
        };
        let nf = f64::from(sums.n);
        TrackingSummary {
            from_tick: count_u32(from),
            target_ticks: sums.n,
            rmse_m: (sums.e2_sum / nf).sqrt(),
            mse_over_trace: sums.e2_sum / sums.trace_sum,
            share_beyond_99: f64::from(sums.beyond) / nf,
        }
    }
}

/// χ² with 2 degrees of freedom, 99 % point.
const CHI2_2_99: f64 = 9.21;

/// One robot's running figures in a [`SummaryAcc`].
#[derive(Debug, Clone)]
struct RobotAcc {
    sensing_disc: Vec<f64>,
    sensing_mean: Vec<f64>,
    comm_disc: Vec<f64>,
    comm_mean: Vec<f64>,
    attacked: u32,
    sensor_down: u32,
    jammed: u32,
    failsafe: u32,
}

/// [`Summary`] computed tick by tick as the run goes, in memory that does not grow with the
/// ticks (the percentiles from [`Quantiles`]: exact up to 8192 samples and for whole numbers below 2048, within 0.1 % above
/// beyond; the last half's mean from [`LastHalfMean`]). [`Summary::of`] a whole log is this
/// accumulator fed every tick, so `vigil sil`, the experiments and the sweeps share one code.
#[derive(Debug, Clone)]
pub struct SummaryAcc {
    scenario: String,
    seed: u64,
    link: LinkKind,
    planner: String,
    dt: f64,
    zones: ZonesSummary,
    sensing_means: Vec<Vector2<f64>>,
    sensing_true: Vec<(Vector2<f64>, f64)>,
    comm_means: Vec<Vector2<f64>>,
    comm_true: Vec<(Vector2<f64>, f64)>,
    ticks: usize,
    trace_all: Mean,
    trace_first_10: Mean,
    trace_last_half: LastHalfMean,
    max_trace: f64,
    tracking: TrackingAcc,
    motion: MotionAcc,
    robots: Vec<RobotAcc>,
    risk_sensing: Vec<ZoneRiskAcc>,
    risk_comm: Vec<ZoneRiskAcc>,
    risk_standoff: Option<ZoneRiskAcc>,
    status: BTreeMap<String, u32>,
    iterations: Quantiles,
    cost: Quantiles,
    rtt: Quantiles,
    instructions: Quantiles,
    events: BTreeMap<String, u32>,
    run_risk: RunRiskCounter,
}

impl SummaryAcc {
    /// Nothing seen yet of a run of `s` that is about to start.
    pub fn new(s: &Scenario, start: &RunStart<'_>) -> SummaryAcc {
        let world = start.world;
        let zone = |mean: [f64; 2], c: Vector2<f64>, size: f64| ZoneSummary {
            mean,
            true_centre: [c.x, c.y],
            size,
        };
        let zones = ZonesSummary {
            sensing: s
                .mission
                .sensing_zones
                .iter()
                .zip(&world.sensing_zones)
                .map(|(f, t)| zone(f.mean, t.centre, t.radius))
                .collect(),
            comm: s
                .mission
                .comm_zones
                .iter()
                .zip(&world.comm_zones)
                .map(|(f, t)| zone(f.mean, t.centre, t.delta))
                .collect(),
        };
        let sensing_means: Vec<Vector2<f64>> = s
            .mission
            .sensing_zones
            .iter()
            .map(|z| Vector2::from(z.mean))
            .collect();
        let comm_means: Vec<Vector2<f64>> = s
            .mission
            .comm_zones
            .iter()
            .map(|z| Vector2::from(z.mean))
            .collect();
        let inf = |n: usize| vec![f64::INFINITY; n];
        let robot = RobotAcc {
            sensing_disc: inf(world.sensing_zones.len()),
            sensing_mean: inf(sensing_means.len()),
            comm_disc: inf(world.comm_zones.len()),
            comm_mean: inf(comm_means.len()),
            attacked: 0,
            sensor_down: 0,
            jammed: 0,
            failsafe: 0,
        };
        SummaryAcc {
            scenario: start.scenario.to_string(),
            seed: start.seed,
            link: start.link,
            planner: start.planner.to_string(),
            dt: start.dt,
            zones,
            sensing_true: world
                .sensing_zones
                .iter()
                .map(|z| (z.centre, z.radius))
                .collect(),
            comm_true: world
                .comm_zones
                .iter()
                .map(|z| (z.centre, z.delta))
                .collect(),
            sensing_means,
            comm_means,
            ticks: 0,
            trace_all: Mean::default(),
            trace_first_10: Mean::default(),
            trace_last_half: LastHalfMean::new(u64::from(start.ticks_planned)),
            max_trace: f64::NAN,
            tracking: TrackingAcc::default(),
            motion: MotionAcc::new(start.dt, &MotionLimits::of(s)),
            robots: vec![robot; s.robots.len()],
            risk_sensing: s
                .mission
                .sensing_zones
                .iter()
                .map(|z| ZoneRiskAcc::new(z.eps))
                .collect(),
            risk_comm: s
                .mission
                .comm_zones
                .iter()
                .map(|z| ZoneRiskAcc::new(1.0 - z.eps))
                .collect(),
            risk_standoff: s.mission.limits().standoff.map(|z| ZoneRiskAcc::new(z.eps)),
            status: BTreeMap::new(),
            iterations: Quantiles::new(),
            cost: Quantiles::new(),
            rtt: Quantiles::new(),
            instructions: Quantiles::new(),
            events: BTreeMap::new(),
            run_risk: RunRiskCounter::default(),
        }
    }

    /// Adds a tick and the events logged in it.
    pub fn push(&mut self, t: &TickRecord, events: &[Event]) {
        let traces = || t.targets.iter().map(|g| g.trace);
        traces().for_each(|x| self.trace_all.push(x));
        if self.ticks < 10 {
            traces().for_each(|x| self.trace_first_10.push(x));
        }
        self.trace_last_half.push_tick(traces());
        self.max_trace = traces()
            .filter(|v| v.is_finite())
            .fold(self.max_trace, f64::max);
        self.tracking.push(t);
        self.motion.push(t);
        self.run_risk.push(t);
        let planned = matches!(t.answer, Answer::Planned(_));
        for (acc, r) in self.robots.iter_mut().zip(&t.robots) {
            let x = r.position;
            for (m, &(c, radius)) in acc.sensing_disc.iter_mut().zip(&self.sensing_true) {
                *m = m.min((x - c).norm() - radius);
            }
            for (m, mean) in acc.sensing_mean.iter_mut().zip(&self.sensing_means) {
                *m = m.min((x - mean).norm());
            }
            for (m, &(c, delta)) in acc.comm_disc.iter_mut().zip(&self.comm_true) {
                *m = m.min((x - c).norm() - delta * r.c_star);
            }
            for (m, mean) in acc.comm_mean.iter_mut().zip(&self.comm_means) {
                *m = m.min((x - mean).norm());
            }
            acc.attacked += u32::from(r.attacked);
            acc.sensor_down += u32::from(!r.sensor_ok);
            acc.jammed += u32::from(r.jammed);
            acc.failsafe += u32::from(r.jammed || !planned);
        }
        let solved = t.answer == Answer::Planned(protocol::Status::Solved);
        for r in &t.risk {
            for (acc, &p) in self.risk_sensing.iter_mut().zip(&r.sensing) {
                acc.push(p, solved);
            }
            for (acc, &p) in self.risk_comm.iter_mut().zip(&r.comm) {
                acc.push(p, solved);
            }
            if let (Some(acc), Some(p)) = (self.risk_standoff.as_mut(), r.standoff) {
                acc.push(p, solved);
            }
        }
        *self
            .status
            .entry(t.answer.as_str().to_string())
            .or_insert(0) += 1;
        if planned {
            self.iterations.push(f64::from(t.iterations));
            self.cost.push(f64::from(t.cost));
            #[allow(clippy::cast_precision_loss, reason = "µs below 2^53")]
            self.rtt.push(t.round_trip_us as f64);
        }
        if let Some(n) = instructions(self.link, t) {
            #[allow(clippy::cast_precision_loss, reason = "counts below 2^53")]
            self.instructions.push(n as f64);
        }
        self.push_events(events);
        self.ticks += 1;
    }

    /// Counts events by kind.
    pub fn push_events(&mut self, events: &[Event]) {
        for e in events {
            *self.events.entry(e.kind.as_str().to_string()).or_insert(0) += 1;
        }
    }

    /// Ticks pushed so far.
    pub fn ticks(&self) -> usize {
        self.ticks
    }

    /// The summary of the ticks pushed so far, with the counters of `end` (the log
    /// [`crate::session::run_observed`] returns: its ticks are not read).
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "instruction counts are whole numbers below 2^53, kept as f64 exactly"
    )]
    pub fn finish(&mut self, end: &RunLog) -> Summary {
        let n_ticks = self.ticks;
        let sim_s = n_ticks as f64 * self.dt;
        let instructions_p50 =
            (self.instructions.count() > 0).then(|| self.instructions.percentile(50.0) as u64);
        let instructions_max =
            (self.instructions.count() > 0).then(|| self.instructions.max() as u64);
        let robots = self
            .robots
            .iter()
            .enumerate()
            .map(|(i, r)| RobotSummary {
                robot: i,
                min_clearance_sensing_disc_m: r.sensing_disc.clone(),
                min_clearance_sensing_mean_m: r.sensing_mean.clone(),
                min_clearance_comm_disc_m: r.comm_disc.clone(),
                min_clearance_comm_mean_m: r.comm_mean.clone(),
                ticks_attacked: r.attacked,
                ticks_sensor_down: r.sensor_down,
                ticks_jammed: r.jammed,
                ticks_failsafe: r.failsafe,
            })
            .collect();
        Summary {
            scenario: self.scenario.clone(),
            seed: self.seed,
            ticks: count_u32(n_ticks),
            interrupted: end.interrupted,
            dt_s: self.dt,
            link: self.link.to_string(),
            planner: self.planner.clone(),
            planner_features: end.planner_features.into(),
            planned_without: end.planned_without.clone(),
            wall_s: end.wall_s,
            ticks_per_s: n_ticks as f64 / end.wall_s,
            speed_vs_real_time: sim_s / end.wall_s,
            mean_trace: self.trace_all.mean(),
            max_trace: self.max_trace,
            mean_trace_first_10: self.trace_first_10.mean(),
            mean_trace_last_half: self.trace_last_half.mean(),
            tracking: self.tracking.finish(),
            motion: self.motion.finish(),
            robots,
            zones: self.zones.clone(),
            exact_risk: RiskSummary {
                sensing: self.risk_sensing.iter().map(ZoneRiskAcc::finish).collect(),
                comm: self.risk_comm.iter().map(ZoneRiskAcc::finish).collect(),
                standoff: self.risk_standoff.as_ref().map(ZoneRiskAcc::finish),
            },
            solver: SolverSummary {
                status: self.status.clone(),
                iterations_p50: self.iterations.percentile(50.0),
                iterations_p99: self.iterations.percentile(99.0),
            },
            tick_cost: Percentiles {
                p50: self.cost.percentile(50.0),
                p99: self.cost.percentile(99.0),
            },
            instructions_p50,
            instructions_max,
            round_trip_us: Percentiles {
                p50: self.rtt.percentile(50.0),
                p99: self.rtt.percentile(99.0),
            },
            link_counters: LinkCounters {
                frames_sent: end.link_stats.frames_sent,
                frames_received: end.link_stats.frames_received,
                crc_errors: end.link_stats.decoder.bad_crc,
                decode_errors: end.link_stats.decoder.errors(),
                link_auth: if end.link_stats.insecure {
                    "insecure"
                } else {
                    "hmac-sha256-64"
                },
                auth_failed: end.link_stats.decoder.auth_failed,
                replayed: end.link_stats.decoder.replayed,
                timeouts: end.timeouts,
                stale_replies: end.stale_replies,
            },
            planner_restarts: end.planner_restarts,
            session_resyncs: end.session_resyncs,
            pacing: end.pacing,
            faults: {
                let f = end.link_stats.faults;
                let t = f.total();
                FaultSummary {
                    dropped: t.dropped,
                    corrupted: t.corrupted,
                    duplicated: t.duplicated,
                    delayed: t.delayed,
                    to_planner: f.to_planner,
                    to_host: f.to_host,
                }
            },
            events: self.events.clone(),
            run_risk: self.run_risk.summary(),
        }
    }
}

impl Summary {
    /// The summary of a run whose log keeps its ticks ([`crate::session::run`]): a
    /// [`SummaryAcc`] fed every tick.
    pub fn of(log: &RunLog, s: &Scenario) -> Summary {
        let start = RunStart {
            scenario: &log.scenario,
            seed: log.seed,
            link: log.link,
            planner: log.planner,
            dt: log.dt,
            ticks_planned: count_u32(log.ticks.len()),
            world: &log.world,
            planner_features: log.planner_features,
            planned_without: &log.planned_without,
        };
        let mut acc = SummaryAcc::new(s, &start);
        acc.push_events(&log.events);
        log.ticks.iter().for_each(|t| acc.push(t, &[]));
        acc.finish(log)
    }

    /// Pretty JSON; a figure that could not be computed (NaN, e.g. no trace at all) is null.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// The files written into the output folder.
pub const FILES: &[&str] = &[
    "summary.json",
    "ticks.csv",
    "targets.csv",
    "events.csv",
    "trajectories.png",
    "trajectories.svg",
    "trace.png",
    "trace.svg",
    "run.mcap",
];

/// Writes every output file into `dir` (created if needed) from a log that keeps its ticks;
/// returns the summary. The same writer as a streamed run ([`crate::report::stream`]).
pub fn write_all(dir: &Path, log: &RunLog, s: &Scenario) -> io::Result<Summary> {
    crate::report::stream::write_log(dir, log, s, crate::report::stream::WriterOptions::default())
}

#[cfg(test)]
#[allow(
    clippy::float_cmp,
    reason = "a percentile is one of the samples, exactly"
)]
mod tests {
    use super::*;

    fn record(answer: Answer, cost: u32) -> TickRecord {
        TickRecord {
            tick: 0,
            time: 0.0,
            robots: Vec::new(),
            targets: Vec::new(),
            answer,
            iterations: 3,
            cost,
            round_trip_us: 0,
            risk: Vec::new(),
            zones: Vec::new(),
        }
    }

    #[test]
    fn instructions_are_forty_per_systick_count_on_the_qemu_link_only() {
        let planned = record(Answer::Planned(protocol::Status::Solved), 24_535);
        assert_eq!(instructions(LinkKind::Qemu, &planned), Some(981_400));
        for link in [LinkKind::Pty, LinkKind::Inproc, LinkKind::Serial] {
            assert_eq!(instructions(link, &planned), None, "{link}");
        }
        assert_eq!(
            instructions(LinkKind::Qemu, &record(Answer::NoReply, 0)),
            None
        );
    }
}
