//! A run's output files: `summary.json`, `ticks.csv`, `targets.csv`, `events.csv`,
//! `trajectories.png`, `trace.png`. Every format is documented in README.md ("host sil").

use std::collections::BTreeMap;
use std::fs;
use std::io;
use std::path::Path;

use nalgebra::Vector2;
use serde::Serialize;

use crate::link::fault::FaultCounts;
use crate::link::LinkKind;
use crate::report::motion::{MotionLimits, MotionSummary};
use crate::report::run_risk::{RunRisk, RunRiskCounter};
use crate::report::{count_u32, plot};
use crate::scenario::Scenario;
use crate::session::pace::PacingSummary;
use crate::session::{Answer, RunLog, TickRecord};

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Ticks run.
    pub ticks: u32,
    /// Tick period (s).
    pub dt_s: f64,
    /// `pty`, `inproc`, `qemu` or `serial`.
    pub link: String,
    /// `risk-aware`, `risk-neutral` or `worst-case` (`--planner`).
    pub planner: String,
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

impl ZoneRisk {
    fn of(log: &RunLog, bound: f64, risk: impl Fn(&crate::risk::exact::RobotRisk) -> f64) -> Self {
        let (mut max, mut max_solved, mut over) = (0.0f64, 0.0f64, 0u32);
        for t in &log.ticks {
            let solved = t.answer == Answer::Planned(protocol::Status::Solved);
            for r in &t.risk {
                let p = risk(r);
                max = max.max(p);
                if solved {
                    max_solved = max_solved.max(p);
                }
                over += u32::from(p > bound);
            }
        }
        ZoneRisk {
            bound,
            max,
            max_solved,
            robot_ticks_over_bound: over,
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

/// Nearest-rank percentile of `v` (sorted in place); NaN for an empty slice.
#[allow(
    clippy::cast_possible_truncation,
    reason = "the rank saturates (NaN to 0) and is clamped to 1..=len right after"
)]
pub fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1]
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v
        .filter(|x| x.is_finite())
        .fold((0.0, 0u32), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / f64::from(n)
    }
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
        let from = if log.ticks.len() > TRACKING_FROM_TICK {
            TRACKING_FROM_TICK
        } else {
            0
        };
        let (mut n, mut e2_sum, mut trace_sum, mut beyond) = (0u32, 0.0, 0.0, 0u32);
        for t in &log.ticks[from..] {
            for g in t.targets.iter().filter(|g| g.trace.is_finite()) {
                let e2 = (g.estimate - g.truth).norm_squared();
                n += 1;
                e2_sum += e2;
                trace_sum += g.trace;
                if e2 > CHI2_2_99 * g.trace {
                    beyond += 1;
                }
            }
        }
        let nf = f64::from(n);
        TrackingSummary {
            from_tick: crate::report::count_u32(from),
            target_ticks: n,
            rmse_m: (e2_sum / nf).sqrt(),
            mse_over_trace: e2_sum / trace_sum,
            share_beyond_99: f64::from(beyond) / nf,
        }
    }
}

/// χ² with 2 degrees of freedom, 99 % point.
const CHI2_2_99: f64 = 9.21;

impl Summary {
    /// The summary of a run.
    pub fn of(log: &RunLog, s: &Scenario) -> Summary {
        let n_ticks = log.ticks.len();
        let traces = |r: std::ops::Range<usize>| {
            mean(
                log.ticks[r]
                    .iter()
                    .flat_map(|t| t.targets.iter().map(|g| g.trace)),
            )
        };
        let all = traces(0..n_ticks);
        let max_trace = log
            .ticks
            .iter()
            .flat_map(|t| t.targets.iter().map(|g| g.trace))
            .filter(|v| v.is_finite())
            .fold(f64::NAN, f64::max);
        let robots = (0..s.robots.len())
            .map(|i| {
                let path = || log.ticks.iter().map(move |t| (t, t.robots[i]));
                let min_over = |f: &dyn Fn(&crate::session::TickRecord, Vector2<f64>) -> f64| {
                    path()
                        .map(|(t, r)| f(t, r.position))
                        .fold(f64::INFINITY, f64::min)
                };
                let sensing = &log.world.sensing_zones;
                let comm = &log.world.comm_zones;
                RobotSummary {
                    robot: i,
                    min_clearance_sensing_disc_m: sensing
                        .iter()
                        .map(|z| min_over(&|_, x| (x - z.centre).norm() - z.radius))
                        .collect(),
                    min_clearance_sensing_mean_m: s
                        .mission
                        .sensing_zones
                        .iter()
                        .map(|z| min_over(&|_, x| (x - Vector2::from(z.mean)).norm()))
                        .collect(),
                    min_clearance_comm_disc_m: comm
                        .iter()
                        .map(|z| {
                            min_over(&|t, x| (x - z.centre).norm() - z.delta * t.robots[i].c_star)
                        })
                        .collect(),
                    min_clearance_comm_mean_m: s
                        .mission
                        .comm_zones
                        .iter()
                        .map(|z| min_over(&|_, x| (x - Vector2::from(z.mean)).norm()))
                        .collect(),
                    ticks_attacked: count_u32(path().filter(|(_, r)| r.attacked).count()),
                    ticks_sensor_down: count_u32(path().filter(|(_, r)| !r.sensor_ok).count()),
                    ticks_jammed: count_u32(path().filter(|(_, r)| r.jammed).count()),
                    ticks_failsafe: count_u32(
                        path()
                            .filter(|(t, r)| r.jammed || !matches!(t.answer, Answer::Planned(_)))
                            .count(),
                    ),
                }
            })
            .collect();
        let mut status = BTreeMap::new();
        for t in &log.ticks {
            *status.entry(t.answer.as_str().to_string()).or_insert(0) += 1;
        }
        let planned = || {
            log.ticks
                .iter()
                .filter(|t| matches!(t.answer, Answer::Planned(_)))
        };
        let mut iterations: Vec<f64> = planned().map(|t| f64::from(t.iterations)).collect();
        let mut cost: Vec<f64> = planned().map(|t| f64::from(t.cost)).collect();
        let mut rtt: Vec<f64> = planned().map(|t| t.round_trip_us as f64).collect();
        let mut instr: Vec<u64> = log
            .ticks
            .iter()
            .filter_map(|t| instructions(log.link, t))
            .collect();
        instr.sort_unstable();
        let instructions_p50 = (!instr.is_empty()).then(|| instr[instr.len().div_ceil(2) - 1]);
        let instructions_max = instr.last().copied();
        let mut events = BTreeMap::new();
        for e in &log.events {
            *events.entry(e.kind.as_str().to_string()).or_insert(0) += 1;
        }
        let zone = |mean: [f64; 2], c: Vector2<f64>, size: f64| ZoneSummary {
            mean,
            true_centre: [c.x, c.y],
            size,
        };
        let sim_s = n_ticks as f64 * log.dt;
        Summary {
            scenario: log.scenario.clone(),
            seed: log.seed,
            ticks: count_u32(n_ticks),
            dt_s: log.dt,
            link: log.link.to_string(),
            planner: log.planner.to_string(),
            wall_s: log.wall_s,
            ticks_per_s: n_ticks as f64 / log.wall_s,
            speed_vs_real_time: sim_s / log.wall_s,
            mean_trace: all,
            max_trace,
            mean_trace_first_10: traces(0..n_ticks.min(10)),
            mean_trace_last_half: traces(n_ticks / 2..n_ticks),
            tracking: TrackingSummary::of(log),
            motion: MotionSummary::of(log, &MotionLimits::of(s)),
            robots,
            zones: ZonesSummary {
                sensing: s
                    .mission
                    .sensing_zones
                    .iter()
                    .zip(&log.world.sensing_zones)
                    .map(|(f, t)| zone(f.mean, t.centre, t.radius))
                    .collect(),
                comm: s
                    .mission
                    .comm_zones
                    .iter()
                    .zip(&log.world.comm_zones)
                    .map(|(f, t)| zone(f.mean, t.centre, t.delta))
                    .collect(),
            },
            exact_risk: RiskSummary {
                sensing: s
                    .mission
                    .sensing_zones
                    .iter()
                    .enumerate()
                    .map(|(l, z)| ZoneRisk::of(log, z.eps, |r| r.sensing[l]))
                    .collect(),
                comm: s
                    .mission
                    .comm_zones
                    .iter()
                    .enumerate()
                    .map(|(k, z)| ZoneRisk::of(log, 1.0 - z.eps, |r| r.comm[k]))
                    .collect(),
            },
            solver: SolverSummary {
                status,
                iterations_p50: percentile(&mut iterations, 50.0),
                iterations_p99: percentile(&mut iterations, 99.0),
            },
            tick_cost: Percentiles {
                p50: percentile(&mut cost, 50.0),
                p99: percentile(&mut cost, 99.0),
            },
            instructions_p50,
            instructions_max,
            round_trip_us: Percentiles {
                p50: percentile(&mut rtt, 50.0),
                p99: percentile(&mut rtt, 99.0),
            },
            link_counters: LinkCounters {
                frames_sent: log.link_stats.frames_sent,
                frames_received: log.link_stats.frames_received,
                crc_errors: log.link_stats.decoder.bad_crc,
                decode_errors: log.link_stats.decoder.errors(),
                link_auth: if log.link_stats.insecure {
                    "insecure"
                } else {
                    "hmac-sha256-64"
                },
                auth_failed: log.link_stats.decoder.auth_failed,
                replayed: log.link_stats.decoder.replayed,
                timeouts: log.timeouts,
                stale_replies: log.stale_replies,
            },
            planner_restarts: log.planner_restarts,
            session_resyncs: log.session_resyncs,
            pacing: log.pacing,
            faults: {
                let f = log.link_stats.faults;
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
            events,
            run_risk: RunRiskCounter::of(&log.ticks),
        }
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
    "trace.png",
];

/// Writes every output file into `dir` (created if needed); returns the summary.
pub fn write_all(dir: &Path, log: &RunLog, s: &Scenario) -> io::Result<Summary> {
    fs::create_dir_all(dir)?;
    let summary = Summary::of(log, s);
    fs::write(dir.join("summary.json"), summary.to_json() + "\n")?;
    write_ticks(&dir.join("ticks.csv"), log, s)?;
    write_targets(&dir.join("targets.csv"), log)?;
    write_events(&dir.join("events.csv"), log)?;
    plot::trajectories(&dir.join("trajectories.png"), log, s)
        .map_err(|e| io::Error::other(e.to_string()))?;
    plot::traces(&dir.join("trace.png"), log).map_err(|e| io::Error::other(e.to_string()))?;
    Ok(summary)
}

fn csv_err(e: csv::Error) -> io::Error {
    io::Error::other(e)
}

fn write_ticks(path: &Path, log: &RunLog, s: &Scenario) -> io::Result<()> {
    let (n_sensing, n_comm) = (s.mission.sensing_zones.len(), s.mission.comm_zones.len());
    let mut w = csv::Writer::from_path(path).map_err(csv_err)?;
    let header = [
        "tick",
        "t",
        "robot",
        "x",
        "y",
        "ux",
        "uy",
        "sensor_ok",
        "link_ok",
        "status",
        "instructions",
    ];
    w.write_record(
        header
            .into_iter()
            .map(String::from)
            .chain((0..n_sensing).map(|l| format!("p_sensing_{l}")))
            .chain((0..n_comm).map(|k| format!("p_jam_{k}"))),
    )
    .map_err(csv_err)?;
    for t in &log.ticks {
        for (i, r) in t.robots.iter().enumerate() {
            let risk = t.risk.get(i).cloned().unwrap_or_default();
            let p = |v: Option<&f64>| v.map_or_else(String::new, |p| format!("{p:.4e}"));
            let fixed = [
                t.tick.to_string(),
                format!("{:.1}", t.time),
                i.to_string(),
                format!("{:.4}", r.position.x),
                format!("{:.4}", r.position.y),
                format!("{:.3}", r.applied[0]),
                format!("{:.3}", r.applied[1]),
                u8::from(r.sensor_ok).to_string(),
                u8::from(!r.jammed).to_string(),
                t.answer.as_str().to_string(),
                instructions(log.link, t).map_or_else(String::new, |n| n.to_string()),
            ];
            w.write_record(
                fixed
                    .into_iter()
                    .chain((0..n_sensing).map(|l| p(risk.sensing.get(l))))
                    .chain((0..n_comm).map(|k| p(risk.comm.get(k)))),
            )
            .map_err(csv_err)?;
        }
    }
    w.flush()
}

fn write_targets(path: &Path, log: &RunLog) -> io::Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(csv_err)?;
    w.write_record([
        "tick", "target", "x_true", "y_true", "x_est", "y_est", "trace",
    ])
    .map_err(csv_err)?;
    for t in &log.ticks {
        for (j, g) in t.targets.iter().enumerate() {
            w.write_record([
                t.tick.to_string(),
                j.to_string(),
                format!("{:.4}", g.truth.x),
                format!("{:.4}", g.truth.y),
                format!("{:.4}", g.estimate.x),
                format!("{:.4}", g.estimate.y),
                if g.trace.is_finite() {
                    format!("{:.6}", g.trace)
                } else {
                    String::new()
                },
            ])
            .map_err(csv_err)?;
        }
    }
    w.flush()
}

fn write_events(path: &Path, log: &RunLog) -> io::Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(csv_err)?;
    w.write_record(["tick", "robot", "event", "detail"])
        .map_err(csv_err)?;
    for e in &log.events {
        w.write_record([
            e.tick.to_string(),
            e.robot.to_string(),
            e.kind.as_str().to_string(),
            e.detail.clone(),
        ])
        .map_err(csv_err)?;
    }
    w.flush()
}

#[cfg(test)]
#[allow(
    clippy::float_cmp,
    reason = "a percentile is one of the samples, exactly"
)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        assert_eq!(percentile(&mut v, 50.0), 50.0);
        assert_eq!(percentile(&mut v, 99.0), 99.0);
        assert_eq!(percentile(&mut v, 100.0), 100.0);
        assert_eq!(percentile(&mut [3.0], 99.0), 3.0);
        assert!(percentile(&mut [], 50.0).is_nan());
    }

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
