//! Monte Carlo over seeds (`vigil sweep`). Each seed draws the true zone centres, the priors,
//! the sensor noise and the targets' noise. Every planner variant runs on the same seeds, so
//! the comparisons between variants are paired.
//!
//! The runs use the in-process f64 planner and run in parallel with rayon. Each run is
//! deterministic given its seed, so a sweep's numbers do not depend on the thread count.
//!
//! # Confidence intervals
//! A figure is reported as mean ± h, with h = t₀.₉₇₅,ₙ₋₁ · s/√n, the 95 % Student-t interval of
//! the mean over n runs. A paired difference (variant − risk-aware, seed by seed) gets the
//! same interval on the per-seed differences.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::report::metrics::{run_inproc, RunMetrics};
use crate::risk::baseline::PlannerKind;
use crate::scenario::Scenario;
use crate::session::RunOptions;

/// One run of a sweep.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SweepRun {
    /// The planner variant.
    pub planner: PlannerKind,
    /// The seed.
    pub seed: u64,
    /// Its figures; `None` if the run failed (see `error`).
    pub metrics: Option<RunMetrics>,
    /// Why the run failed.
    pub error: Option<String>,
}

/// Mean ± half-width of a 95 % confidence interval.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Interval {
    /// The mean.
    pub mean: f64,
    /// The half-width h: the interval is mean ± h.
    pub half_width: f64,
    /// Samples.
    pub n: usize,
}

impl Interval {
    /// The 95 % Student-t interval of the mean of `v` (NaN half-width for n < 2).
    pub fn of(v: &[f64]) -> Interval {
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let half_width = if n < 2 {
            f64::NAN
        } else {
            let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
            t_975(n - 1) * (var / n as f64).sqrt()
        };
        Interval {
            mean,
            half_width,
            n,
        }
    }

    /// The interval's lower end.
    pub fn low(&self) -> f64 {
        self.mean - self.half_width
    }

    /// The interval's upper end.
    pub fn high(&self) -> f64 {
        self.mean + self.half_width
    }
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom: a table to 30, then the
/// Cornish–Fisher expansion z + (z³ + z)/4df + (5z⁵ + 16z³ + 3z)/96df², which is within 1e-4
/// of the exact value from df = 30 on.
pub fn t_975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::NAN,
        1..=30 => TABLE[df - 1],
        _ => {
            let z: f64 = 1.959_963_984_540_054;
            let d = df as f64;
            z + (z.powi(3) + z) / (4.0 * d)
                + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * d * d)
        }
    }
}

/// One planner variant's figures over the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct VariantSummary {
    /// The variant.
    pub planner: PlannerKind,
    /// Runs that completed.
    pub runs: usize,
    /// Runs that failed.
    pub failed: usize,
    /// Mean trace (m²).
    pub mean_trace: Interval,
    /// The estimate's RMSE against the truth (m).
    pub rmse_m: Interval,
    /// The share of target-ticks beyond the 99 % bound (e² > 9.21·trace).
    pub share_beyond_99: Interval,
    /// A run's mean squared error over its mean trace (about 1 for a consistent filter).
    pub mse_over_trace: Interval,
    /// The fraction of ticks with a robot inside a true sensing disc.
    pub in_zone_fraction: Interval,
    /// The fraction of ticks with a robot jammed.
    pub jammed_fraction: Interval,
    /// The least distance to a zone mean (m).
    pub min_distance_to_zone_mean_m: Interval,
    /// The largest exact risk over its bound at a Solved tick, over every run.
    pub max_risk_over_bound_solved: f64,
    /// Motion: the share of moving pairs of ticks that turn by more than 90°.
    pub turns_over_90_share: Interval,
    /// Motion: the p99 of ‖Δu‖/dt over a run's robot-ticks (m/s²).
    pub accel_p99_mps2: Interval,
    /// Motion: a run's largest ‖Δu‖/dt (m/s²).
    pub accel_peak_mps2: Interval,
    /// Motion: the largest ‖Δu‖/dt over every run (m/s²).
    pub accel_peak_max_mps2: f64,
    /// Motion: the least share, over the runs, of the planner's applied commands within a_max
    /// (`None` without an acceleration bound).
    pub accel_within_limit_least: Option<f64>,
    /// Motion: a run's least distance of a robot to a true target (m).
    pub min_target_distance_m: Interval,
    /// Motion: the least distance of a robot to a true target over every run (m).
    pub min_target_distance_least_m: f64,
    /// Motion: a run's mean path length per robot (m).
    pub path_length_mean_m: Interval,
    /// Motion: the share of robot-ticks at the speed bound.
    pub share_at_speed_limit: Interval,
    /// Motion: the share of robot-ticks at the acceleration bound (`None` without one).
    pub share_at_accel_limit: Option<Interval>,
    /// Motion: the share of robot-ticks at least d_s from every true target (`None` without a
    /// standoff).
    pub share_beyond_standoff: Option<Interval>,
    /// Motion: the largest share, over the runs, of robot-ticks closer than d_s/2 to a true
    /// target (`None` without a standoff).
    pub share_below_half_standoff_most: Option<f64>,
    /// Run-level risk: a run's share of robot-ticks jammed.
    pub jammed_robot_share: Interval,
    /// Run-level risk: P(jammed at the next tick | jammed now), pooled over every run's robots
    /// and consecutive ticks (`None` if no robot was ever jammed).
    pub jammed_again_pooled: Option<f64>,
    /// Run-level risk: the longest jammed spell over every run (ticks).
    pub longest_jammed_spell_max: u32,
    /// Run-level risk: runs with a jammed spell longer than
    /// [`crate::report::run_risk::LONG_SPELL`] ticks.
    pub runs_with_long_jammed_spell: usize,
    /// Run-level risk: `stuck` events summed over the runs.
    pub stuck_events: u64,
    /// Run-level risk: runs with at least one `stuck` event.
    pub runs_with_stuck: usize,
    /// Solver answers summed over every run and tick.
    pub status: BTreeMap<String, u64>,
    /// Paired with risk-aware, seed by seed: this variant's mean trace minus risk-aware's
    /// (`None` for risk-aware itself, or when it did not run).
    pub mean_trace_minus_risk_aware: Option<Interval>,
    /// Paired: this variant's RMSE minus risk-aware's (m).
    pub rmse_m_minus_risk_aware: Option<Interval>,
    /// Paired: this variant's in-zone fraction minus risk-aware's.
    pub in_zone_fraction_minus_risk_aware: Option<Interval>,
    /// Paired: this variant's jammed fraction minus risk-aware's.
    pub jammed_fraction_minus_risk_aware: Option<Interval>,
    /// Paired: this variant's share of turns over 90° minus risk-aware's.
    pub turns_over_90_share_minus_risk_aware: Option<Interval>,
    /// Paired: this variant's p99 acceleration minus risk-aware's (m/s²).
    pub accel_p99_mps2_minus_risk_aware: Option<Interval>,
    /// Paired: this variant's mean path length minus risk-aware's (m).
    pub path_length_mean_m_minus_risk_aware: Option<Interval>,
    /// Paired: this variant's least distance to a target minus risk-aware's (m).
    pub min_target_distance_m_minus_risk_aware: Option<Interval>,
}

/// A whole sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepResult {
    /// The scenario's name.
    pub scenario: String,
    /// The seeds run: `first_seed .. first_seed + runs`.
    pub first_seed: u64,
    /// Runs per variant.
    pub runs: usize,
    /// Ticks per run.
    pub ticks: u32,
    /// Per variant, in the order asked.
    pub variants: Vec<VariantSummary>,
    /// Every run.
    pub all: Vec<SweepRun>,
}

/// One run of a sweep to do: a scenario (a grid point's, by index), a planner, a seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Job {
    /// The grid point (index into the plan's scenarios); 0 without a grid.
    pub point: usize,
    /// The planner variant.
    pub planner: PlannerKind,
    /// The seed.
    pub seed: u64,
}

/// The jobs of `points` scenarios × `planners` × `runs` seeds from `first_seed`, in the
/// sweep's order: point, then planner, then seed. A shard is a slice of this order
/// ([`crate::study::shard`]), so the order is part of the output's definition.
pub fn jobs(points: usize, planners: &[PlannerKind], first_seed: u64, runs: usize) -> Vec<Job> {
    (0..points)
        .flat_map(|point| {
            planners.iter().flat_map(move |&planner| {
                (0..runs as u64).map(move |i| Job {
                    point,
                    planner,
                    seed: first_seed + i,
                })
            })
        })
        .collect()
}

/// Runs each job on its scenario (`scenarios[job.point]`), in parallel, `ticks` ticks per run
/// (`None`: the scenario's). `progress` is called once per finished run, from any thread.
/// The runs come back in the jobs' order.
pub fn run_jobs(
    scenarios: &[Scenario],
    jobs: &[Job],
    ticks: Option<u32>,
    progress: &(dyn Fn() + Sync),
) -> Vec<SweepRun> {
    jobs.par_iter()
        .map(|job| {
            let s = &scenarios[job.point];
            let mut opts = RunOptions::for_scenario(s);
            opts.seed = job.seed;
            opts.planner = job.planner;
            if let Some(t) = ticks {
                opts.ticks = t;
            }
            let result = run_inproc(s, &opts);
            progress();
            match result {
                Ok(log) => SweepRun {
                    planner: job.planner,
                    seed: job.seed,
                    metrics: Some(RunMetrics::of(&log, s)),
                    error: None,
                },
                Err(e) => SweepRun {
                    planner: job.planner,
                    seed: job.seed,
                    metrics: None,
                    error: Some(e.to_string()),
                },
            }
        })
        .collect()
}

/// Runs `s` for `runs` seeds from `first_seed`, with each planner in `planners`, `ticks`
/// ticks per run (`None`: the scenario's). `progress` is called once per finished run, from
/// any thread.
pub fn sweep(
    s: &Scenario,
    planners: &[PlannerKind],
    first_seed: u64,
    runs: usize,
    ticks: Option<u32>,
    progress: &(dyn Fn() + Sync),
) -> SweepResult {
    let all = run_jobs(
        std::slice::from_ref(s),
        &jobs(1, planners, first_seed, runs),
        ticks,
        progress,
    );
    summarize(
        &s.name,
        planners,
        first_seed,
        runs,
        ticks.unwrap_or(s.ticks),
        all,
    )
}

/// The sweep's figures from its runs (`all`, every planner × seed, in any order within a
/// planner): per variant the intervals, and the paired differences with risk-aware.
pub fn summarize(
    scenario: &str,
    planners: &[PlannerKind],
    first_seed: u64,
    runs: usize,
    ticks: u32,
    all: Vec<SweepRun>,
) -> SweepResult {
    let by_seed = |p: PlannerKind| -> BTreeMap<u64, &RunMetrics> {
        all.iter()
            .filter(|r| r.planner == p)
            .filter_map(|r| r.metrics.as_ref().map(|m| (r.seed, m)))
            .collect()
    };
    let aware = by_seed(PlannerKind::RiskAware);
    let in_zone = |m: &RunMetrics| f64::from(m.ticks_in_sensing_disc) / f64::from(m.ticks.max(1));
    let jammed = |m: &RunMetrics| f64::from(m.ticks_jammed) / f64::from(m.ticks.max(1));
    let variants = planners
        .iter()
        .map(|&p| {
            let mine = by_seed(p);
            let ms: Vec<&RunMetrics> = mine.values().copied().collect();
            let col =
                |f: &dyn Fn(&RunMetrics) -> f64| -> Vec<f64> { ms.iter().map(|m| f(m)).collect() };
            let paired = |f: &dyn Fn(&RunMetrics) -> f64| -> Option<Interval> {
                if p == PlannerKind::RiskAware || aware.is_empty() {
                    return None;
                }
                let d: Vec<f64> = mine
                    .iter()
                    .filter_map(|(seed, m)| aware.get(seed).map(|a| f(m) - f(a)))
                    .collect();
                Some(Interval::of(&d))
            };
            // A figure about a limit the scenario sets (`None` for every run otherwise).
            let col_some = |f: &dyn Fn(&RunMetrics) -> Option<f64>| -> Option<Vec<f64>> {
                let v: Vec<f64> = ms.iter().filter_map(|m| f(m)).collect();
                (!v.is_empty()).then_some(v)
            };
            let fold =
                |v: Vec<f64>, start: f64, f: fn(f64, f64) -> f64| v.into_iter().fold(start, f);
            let mut status = BTreeMap::new();
            for m in &ms {
                for (k, v) in &m.status {
                    *status.entry(k.clone()).or_insert(0u64) += u64::from(*v);
                }
            }
            VariantSummary {
                planner: p,
                runs: ms.len(),
                failed: all
                    .iter()
                    .filter(|r| r.planner == p && r.metrics.is_none())
                    .count(),
                mean_trace: Interval::of(&col(&|m| m.mean_trace)),
                rmse_m: Interval::of(&col(&|m| m.rmse_m)),
                share_beyond_99: Interval::of(&col(&|m| m.share_beyond_99)),
                mse_over_trace: Interval::of(&col(&|m| m.mse_over_trace)),
                in_zone_fraction: Interval::of(&col(&in_zone)),
                jammed_fraction: Interval::of(&col(&jammed)),
                min_distance_to_zone_mean_m: Interval::of(&col(&|m| m.min_distance_to_zone_mean_m)),
                max_risk_over_bound_solved: ms
                    .iter()
                    .map(|m| m.max_risk_over_bound_solved)
                    .fold(0.0, f64::max),
                turns_over_90_share: Interval::of(&col(&|m| m.turns_over_90_share)),
                accel_p99_mps2: Interval::of(&col(&|m| m.accel_p99_mps2)),
                accel_peak_mps2: Interval::of(&col(&|m| m.accel_peak_mps2)),
                accel_peak_max_mps2: fold(col(&|m| m.accel_peak_mps2), f64::NAN, f64::max),
                accel_within_limit_least: col_some(&|m| m.accel_within_limit_share)
                    .map(|v| fold(v, f64::NAN, f64::min)),
                min_target_distance_m: Interval::of(&col(&|m| m.min_target_distance_m)),
                min_target_distance_least_m: fold(
                    col(&|m| m.min_target_distance_m),
                    f64::NAN,
                    f64::min,
                ),
                path_length_mean_m: Interval::of(&col(&|m| m.path_length_mean_m)),
                share_at_speed_limit: Interval::of(&col(&|m| m.share_at_speed_limit)),
                share_at_accel_limit: col_some(&|m| m.share_at_accel_limit)
                    .map(|v| Interval::of(&v)),
                share_beyond_standoff: col_some(&|m| m.share_beyond_standoff)
                    .map(|v| Interval::of(&v)),
                share_below_half_standoff_most: col_some(&|m| m.share_below_half_standoff)
                    .map(|v| fold(v, f64::NAN, f64::max)),
                jammed_robot_share: Interval::of(&col(&|m| m.run_risk.jammed_share)),
                jammed_again_pooled: {
                    let (again, pairs) = ms.iter().fold((0u64, 0u64), |(a, p), m| {
                        (
                            a + m.run_risk.jammed_next_too,
                            p + m.run_risk.jammed_with_next,
                        )
                    });
                    (pairs > 0).then(|| again as f64 / pairs as f64)
                },
                longest_jammed_spell_max: ms
                    .iter()
                    .map(|m| m.run_risk.longest_jammed_spell)
                    .max()
                    .unwrap_or(0),
                runs_with_long_jammed_spell: ms
                    .iter()
                    .filter(|m| m.run_risk.long_jammed_spells > 0)
                    .count(),
                stuck_events: ms.iter().map(|m| u64::from(m.run_risk.stuck_events)).sum(),
                runs_with_stuck: ms.iter().filter(|m| m.run_risk.stuck_events > 0).count(),
                status,
                mean_trace_minus_risk_aware: paired(&|m| m.mean_trace),
                rmse_m_minus_risk_aware: paired(&|m| m.rmse_m),
                in_zone_fraction_minus_risk_aware: paired(&in_zone),
                jammed_fraction_minus_risk_aware: paired(&jammed),
                turns_over_90_share_minus_risk_aware: paired(&|m| m.turns_over_90_share),
                accel_p99_mps2_minus_risk_aware: paired(&|m| m.accel_p99_mps2),
                path_length_mean_m_minus_risk_aware: paired(&|m| m.path_length_mean_m),
                min_target_distance_m_minus_risk_aware: paired(&|m| m.min_target_distance_m),
            }
        })
        .collect();
    SweepResult {
        scenario: scenario.to_string(),
        first_seed,
        runs,
        ticks,
        variants,
        all,
    }
}

impl SweepResult {
    /// The results as a Markdown table.
    pub fn markdown(&self) -> String {
        let ci = |i: &Interval, digits: usize| {
            format!("{:.*} ± {:.*}", digits, i.mean, digits, i.half_width)
        };
        let mut t = format!(
            "Sweep of {}: {} seeds ({}..{}) × {} ticks per planner; mean ± 95 % CI.\n\n\
             | planner | mean trace (m²) | RMSE (m) | MSE / trace | beyond 99 % | in-zone fraction | jammed fraction | min distance to zone mean (m) | max exact risk / bound (Solved) | solver status | failed runs |\n\
             |---|---|---|---|---|---|---|---|---|---|---|\n",
            self.scenario,
            self.runs,
            self.first_seed,
            self.first_seed + self.runs as u64,
            self.ticks
        );
        for v in &self.variants {
            let status: Vec<String> = v.status.iter().map(|(k, n)| format!("{k} {n}")).collect();
            t += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {:.3} | {} | {} |\n",
                v.planner,
                ci(&v.mean_trace, 4),
                ci(&v.rmse_m, 3),
                ci(&v.mse_over_trace, 2),
                ci(&v.share_beyond_99, 4),
                ci(&v.in_zone_fraction, 4),
                ci(&v.jammed_fraction, 4),
                ci(&v.min_distance_to_zone_mean_m, 3),
                v.max_risk_over_bound_solved,
                status.join(", "),
                v.failed
            );
        }
        t += "\nMotion: each run's figure, mean ± 95 % CI over the runs (shares are fractions of the robot-ticks; turns, of the moving pairs of ticks; `-`: the scenario sets no such limit):\n\n\
              | planner | turns > 90° | accel p99 (m/s²) | accel peak (m/s²), max | min distance to a target (m), least | path length per robot (m) | at speed limit | at accel limit | within a_max, least run | beyond standoff | below d_s/2, worst run |\n\
              |---|---|---|---|---|---|---|---|---|---|---|\n";
        for v in &self.variants {
            let opt = |i: &Option<Interval>, d: usize| i.as_ref().map_or("-".into(), |i| ci(i, d));
            let worst = |x: Option<f64>| x.map_or("-".into(), |x| format!("{x:.4}"));
            t += &format!(
                "| {} | {} | {} | {} (max {:.2}) | {} (least {:.3}) | {} | {} | {} | {} | {} | {} |\n",
                v.planner,
                ci(&v.turns_over_90_share, 4),
                ci(&v.accel_p99_mps2, 2),
                ci(&v.accel_peak_mps2, 2),
                v.accel_peak_max_mps2,
                ci(&v.min_target_distance_m, 3),
                v.min_target_distance_least_m,
                ci(&v.path_length_mean_m, 2),
                ci(&v.share_at_speed_limit, 4),
                opt(&v.share_at_accel_limit, 4),
                worst(v.accel_within_limit_least),
                opt(&v.share_beyond_standoff, 4),
                worst(v.share_below_half_standoff_most),
            );
        }
        t += &format!(
            "\nRun-level risk (the world's truth; per-tick bounds hold tick by tick, these are over the run): share of robot-ticks jammed, mean ± 95 % CI over the runs; P(jammed at the next tick | jammed now), pooled over the runs; the longest jammed spell over the runs; runs with a spell over {} ticks; `stuck` events (a robot parked while its nearest target moves away) over the runs, and runs with one:\n\n\
              | planner | jammed robot-ticks | P(jammed again) | longest jammed spell (ticks) | runs with a spell > {} | stuck events (runs) |\n|---|---|---|---|---|---|\n",
            crate::report::run_risk::LONG_SPELL,
            crate::report::run_risk::LONG_SPELL
        );
        for v in &self.variants {
            t += &format!(
                "| {} | {} | {} | {} | {} | {} ({}) |\n",
                v.planner,
                ci(&v.jammed_robot_share, 4),
                v.jammed_again_pooled
                    .map_or("-".into(), |p| format!("{p:.3}")),
                v.longest_jammed_spell_max,
                v.runs_with_long_jammed_spell,
                v.stuck_events,
                v.runs_with_stuck
            );
        }
        let paired: Vec<&VariantSummary> = self
            .variants
            .iter()
            .filter(|v| v.mean_trace_minus_risk_aware.is_some())
            .collect();
        if !paired.is_empty() {
            t += "\nPaired with risk-aware on the same seeds (variant − risk-aware, mean ± 95 % CI):\n\n\
                  | planner | Δ mean trace (m²) | Δ RMSE (m) | Δ in-zone fraction | Δ jammed fraction | Δ turns > 90° | Δ accel p99 (m/s²) | Δ path length (m) | Δ min distance to a target (m) |\n|---|---|---|---|---|---|---|---|---|\n";
            for v in paired {
                let f =
                    |i: &Option<Interval>, d: usize| i.as_ref().map_or("-".into(), |i| ci(i, d));
                t += &format!(
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                    v.planner,
                    f(&v.mean_trace_minus_risk_aware, 5),
                    f(&v.rmse_m_minus_risk_aware, 4),
                    f(&v.in_zone_fraction_minus_risk_aware, 4),
                    f(&v.jammed_fraction_minus_risk_aware, 4),
                    f(&v.turns_over_90_share_minus_risk_aware, 4),
                    f(&v.accel_p99_mps2_minus_risk_aware, 2),
                    f(&v.path_length_mean_m_minus_risk_aware, 2),
                    f(&v.min_target_distance_m_minus_risk_aware, 3)
                );
            }
        }
        t
    }

    /// Pretty JSON (NaN as null).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp, reason = "table values and exact means")]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_the_table_and_the_normal_limit() {
        assert_eq!(t_975(1), 12.706);
        assert_eq!(t_975(30), 2.042);
        // Exact t₀.₉₇₅ for 40, 100 and 1000 degrees of freedom.
        for (df, exact) in [(40, 2.021_075), (100, 1.983_972), (1000, 1.962_339)] {
            assert!((t_975(df) - exact).abs() < 1e-4, "{df}: {}", t_975(df));
        }
        assert!(t_975(0).is_nan());
    }

    #[test]
    fn an_interval_holds_the_mean_and_shrinks_with_n() {
        let v: Vec<f64> = (0..10).map(f64::from).collect();
        let i = Interval::of(&v);
        assert_eq!(i.mean, 4.5);
        // s = 3.0277, t₉ = 2.262: h = 2.262·3.0277/√10 = 2.1658.
        assert!((i.half_width - 2.1658).abs() < 1e-3, "{}", i.half_width);
        let w: Vec<f64> = (0..1000).map(|k| f64::from(k % 10)).collect();
        assert!(Interval::of(&w).half_width < i.half_width / 5.0);
        assert!(Interval::of(&[1.0]).half_width.is_nan());
    }
}
