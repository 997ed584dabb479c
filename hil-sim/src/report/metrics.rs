//! The figures that compare runs, shared by `vigil experiment` (one row per run) and
//! `vigil sweep` (their mean over seeds): tracking, the zones, and the motion's quality
//! ([`crate::report::motion`]).

use std::collections::BTreeMap;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::report::run_risk::RunRisk;

use crate::link::inproc::InProcLink;
use crate::report::count_u32;
use crate::report::output::Summary;
use crate::scenario::Scenario;
use crate::session::{run, Answer, RunError, RunLog, RunOptions};

/// One run's comparison figures.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunMetrics {
    /// Ticks run.
    pub ticks: u32,
    /// Mean of the planner's trace over every tick and target (m²).
    pub mean_trace: f64,
    /// The estimate's root mean squared error against the truth (m), from tick 20
    /// ([`crate::report::output::TrackingSummary`]).
    pub rmse_m: f64,
    /// The share of target-ticks whose squared error is beyond 9.21 × the trace (99 % bound).
    pub share_beyond_99: f64,
    /// The estimate's mean squared error over the mean trace, from tick 20: about 1 for a
    /// consistent filter ([`crate::report::output::TrackingSummary`]).
    pub mse_over_trace: f64,
    /// The least distance of any robot to any zone's mean μ over the run (m).
    pub min_distance_to_zone_mean_m: f64,
    /// The mean over ticks of the least robot-to-zone-mean distance that tick (m).
    pub mean_distance_to_zone_mean_m: f64,
    /// The least gap between a robot and a zone's disc drawn around its mean, over the run
    /// (m): ‖x − μ‖ − r for a sensing zone, ‖x − μ‖ − δ₂·c* for a jammer (c* at the tick's
    /// positions; the gap of eq. 13). The chance constraints keep it ≥ a multiple of σ.
    pub min_gap_to_zone_disc_m: f64,
    /// Ticks with at least one robot inside a true sensing disc.
    pub ticks_in_sensing_disc: u32,
    /// Ticks with at least one robot jammed.
    pub ticks_jammed: u32,
    /// Ticks with at least one robot attacked (inside a true sensing disc, or jammed).
    pub ticks_attacked: u32,
    /// The largest exact risk over its bound (ε₁, or 1 − ε₂) over every zone and the ticks the
    /// solver reported Solved; ≤ 1 is the paper's guarantee. 0 without zones.
    pub max_risk_over_bound_solved: f64,
    /// Over the last half of the run: the share of ticks where the robots split evenly over
    /// the targets, each robot counted for its nearest target (M/N robots per target, or
    /// ⌊M/N⌋ and ⌈M/N⌉ when N does not divide M).
    pub even_split_last_half: f64,
    /// Motion: among moving pairs of ticks, the share turning by more than 90°
    /// ([`crate::report::motion::MotionSummary`], the source of every motion figure here).
    pub turns_over_90_share: f64,
    /// Motion: the 99th percentile of ‖Δu‖/dt over every robot-tick (m/s²).
    pub accel_p99_mps2: f64,
    /// Motion: the largest ‖Δu‖/dt over every robot-tick (m/s²).
    pub accel_peak_mps2: f64,
    /// Motion: the share of the planner's applied commands within a_max (`None` without an
    /// acceleration bound).
    pub accel_within_limit_share: Option<f64>,
    /// Motion: the least distance of any robot to any true target over the run (m).
    pub min_target_distance_m: f64,
    /// Motion: the mean over robots of the path length (m).
    pub path_length_mean_m: f64,
    /// Motion: the share of robot-ticks at the speed bound (within 1 %).
    pub share_at_speed_limit: f64,
    /// Motion: the share of robot-ticks at the acceleration bound (within 1 %; `None` without
    /// one).
    pub share_at_accel_limit: Option<f64>,
    /// Motion: the share of robot-ticks at least d_s from every true target (`None` without a
    /// standoff).
    pub share_beyond_standoff: Option<f64>,
    /// Motion: the share of robot-ticks closer than d_s/2 to a true target (`None` without a
    /// standoff).
    pub share_below_half_standoff: Option<f64>,
    /// Ticks per solver answer (`solved`, `iteration_limit`, …).
    pub status: BTreeMap<String, u32>,
    /// Run-level risk ([`crate::report::run_risk`]).
    pub run_risk: RunRisk,
}

impl RunMetrics {
    /// The figures of a finished run.
    pub fn of(log: &RunLog, s: &Scenario) -> RunMetrics {
        let summary = Summary::of(log, s);
        let means: Vec<Vector2<f64>> = s
            .mission
            .sensing_zones
            .iter()
            .map(|z| Vector2::from(z.mean))
            .chain(s.mission.comm_zones.iter().map(|z| Vector2::from(z.mean)))
            .collect();
        let per_tick_min: Vec<f64> = log
            .ticks
            .iter()
            .map(|t| {
                t.robots
                    .iter()
                    .flat_map(|r| means.iter().map(move |m| (r.position - m).norm()))
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        let n = log.ticks.len();
        let min_gap_to_zone_disc_m =
            log.ticks
                .iter()
                .flat_map(|t| t.robots.iter())
                .flat_map(|r| {
                    let sensing = s
                        .mission
                        .sensing_zones
                        .iter()
                        .map(move |z| (r.position - Vector2::from(z.mean)).norm() - z.radius);
                    let comm = s.mission.comm_zones.iter().map(move |z| {
                        (r.position - Vector2::from(z.mean)).norm() - z.delta * r.c_star
                    });
                    sensing.chain(comm)
                })
                .fold(f64::INFINITY, f64::min);
        let any = |f: &dyn Fn(&crate::session::RobotRecord) -> bool| {
            count_u32(log.ticks.iter().filter(|t| t.robots.iter().any(f)).count())
        };
        let max_risk_over_bound_solved = summary
            .exact_risk
            .sensing
            .iter()
            .chain(&summary.exact_risk.comm)
            .map(|z| z.max_solved / z.bound)
            .fold(0.0, f64::max);
        let motion = &summary.motion;
        let (m, k) = (s.robots.len(), s.targets.len());
        let last_half = &log.ticks[n / 2..];
        let even = last_half
            .iter()
            .filter(|t| {
                let mut count = vec![0usize; k];
                for r in &t.robots {
                    let nearest = (0..k).min_by(|&a, &b| {
                        let da = (t.targets[a].truth - r.position).norm();
                        let db = (t.targets[b].truth - r.position).norm();
                        da.total_cmp(&db)
                    });
                    if let Some(j) = nearest {
                        count[j] += 1;
                    }
                }
                k > 0 && count.iter().all(|&c| c == m / k || c == m.div_ceil(k))
            })
            .count();
        RunMetrics {
            ticks: count_u32(n),
            mean_trace: summary.mean_trace,
            rmse_m: summary.tracking.rmse_m,
            share_beyond_99: summary.tracking.share_beyond_99,
            mse_over_trace: summary.tracking.mse_over_trace,
            min_distance_to_zone_mean_m: per_tick_min.iter().copied().fold(f64::INFINITY, f64::min),
            mean_distance_to_zone_mean_m: if n == 0 {
                f64::NAN
            } else {
                per_tick_min.iter().sum::<f64>() / n as f64
            },
            min_gap_to_zone_disc_m,
            ticks_in_sensing_disc: any(&|r| r.attacked),
            ticks_jammed: any(&|r| r.jammed),
            ticks_attacked: any(&|r| r.attacked || r.jammed),
            max_risk_over_bound_solved,
            even_split_last_half: if last_half.is_empty() {
                f64::NAN
            } else {
                even as f64 / last_half.len() as f64
            },
            turns_over_90_share: motion.turns_over_90_share,
            accel_p99_mps2: motion.accel_p99_mps2,
            accel_peak_mps2: motion.accel_peak_mps2,
            accel_within_limit_share: motion.accel_within_limit_share,
            min_target_distance_m: motion.min_target_distance_m,
            path_length_mean_m: motion.path_length_mean_m,
            share_at_speed_limit: motion.share_at_speed_limit,
            share_at_accel_limit: motion.share_at_accel_limit,
            share_beyond_standoff: motion.share_beyond_standoff,
            share_below_half_standoff: motion.share_below_half_standoff,
            status: summary.solver.status,
            run_risk: summary.run_risk,
        }
    }

    /// Ticks the solver reported Solved.
    pub fn solved(&self) -> u32 {
        self.status
            .get(Answer::Planned(protocol::Status::Solved).as_str())
            .copied()
            .unwrap_or(0)
    }
}

/// Runs a scenario with an in-process f64 planner (every frame still through the protocol), as
/// `vigil sil --link inproc` does.
pub fn run_inproc(s: &Scenario, opts: &RunOptions) -> Result<RunLog, RunError> {
    let mut link = InProcLink::<f64>::new();
    run(s, &mut link, opts, &mut |_| {})
}
