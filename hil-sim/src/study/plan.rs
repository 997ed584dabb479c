//! A sweep over a parameter grid and seeds (`vigil sweep`), and its outputs.
//!
//! A [`SweepPlan`] is the base scenario, the grid's points ([`crate::study::grid`]), the
//! planner variants and the seeds. Its jobs are point × planner × seed, in that order
//! ([`jobs`]); every figure of the outputs is a function of the plan's description
//! ([`PlanMeta`]) and the runs, so a sweep run in shards and merged ([`crate::study::shard`])
//! writes the same bytes as one run whole.
//!
//! Outputs ([`GridResult::write`]):
//! - without `--set` (one point): `sweep.md`, `sweep.json` and `runs.csv` as
//!   [`SweepResult`] has them;
//! - with a grid: `sweep.md` has a table of the main figures against the parameters, then each
//!   point's full tables; `sweep.json` has `grid` (the keys) and `points` (each point's values
//!   and its [`SweepResult`]); `runs.csv` starts with one column per key; and
//!   `sweep-<figure>.png` plots each main figure against the first key, one line per planner
//!   (and per value of the other keys), with its 95 % interval.

use std::io;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::risk::baseline::PlannerKind;
use crate::scenario::Scenario;
use crate::study::grid::Grid;
use crate::study::sweep::{
    jobs, run_jobs, summarize, Interval, Job, SweepResult, SweepRun, VariantSummary,
};

/// What a sweep is, as far as its outputs depend on it: shards must agree on all of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanMeta {
    /// The base scenario's name.
    pub scenario: String,
    /// The base scenario's TOML, as read.
    pub base_toml: String,
    /// The grid's keys (empty without `--set`).
    pub keys: Vec<String>,
    /// Per point, its values (TOML, one line each), in the grid's order.
    pub points: Vec<Vec<String>>,
    /// Ticks per run, per point.
    pub ticks: Vec<u32>,
    /// The planner variants, in the order asked.
    pub planners: Vec<PlannerKind>,
    /// The first seed.
    pub first_seed: u64,
    /// Seeds per planner and point.
    pub runs: usize,
}

impl PlanMeta {
    /// The jobs, in the sweep's order.
    pub fn jobs(&self) -> Vec<Job> {
        jobs(
            self.points.len(),
            &self.planners,
            self.first_seed,
            self.runs,
        )
    }
}

/// A sweep ready to run: its description and each point's scenario.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// The description.
    pub meta: PlanMeta,
    /// Each point's scenario, validated.
    pub scenarios: Vec<Scenario>,
    /// `--ticks`, overriding the scenarios'.
    ticks: Option<u32>,
}

impl SweepPlan {
    /// The plan of `grid` over the scenario `base_toml`: every point's scenario is built and
    /// validated here, before anything runs. Errors name the `--set` key and the field.
    pub fn new(
        base_toml: &str,
        grid: &Grid,
        planners: &[PlannerKind],
        first_seed: u64,
        runs: usize,
        ticks: Option<u32>,
    ) -> Result<SweepPlan, String> {
        let base: toml::Table = toml::from_str(base_toml).map_err(|e| format!("scenario: {e}"))?;
        let points = grid.points();
        let scenarios = points
            .iter()
            .map(|p| p.scenario(&base))
            .collect::<Result<Vec<_>, _>>()?;
        let scenario = scenarios
            .first()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        Ok(SweepPlan {
            meta: PlanMeta {
                scenario,
                base_toml: base_toml.to_string(),
                keys: grid.keys(),
                points: points.iter().map(|p| p.values()).collect(),
                ticks: scenarios.iter().map(|s| ticks.unwrap_or(s.ticks)).collect(),
                planners: planners.to_vec(),
                first_seed,
                runs,
            },
            scenarios,
            ticks,
        })
    }

    /// Runs the jobs whose index `keep` accepts (all of them for a whole sweep), in parallel;
    /// each run with its job index.
    pub fn run(
        &self,
        keep: &dyn Fn(usize) -> bool,
        progress: &(dyn Fn() + Sync),
    ) -> Vec<(u32, SweepRun)> {
        let (index, jobs): (Vec<u32>, Vec<Job>) = self
            .meta
            .jobs()
            .into_iter()
            .enumerate()
            .filter(|(i, _)| keep(*i))
            .map(|(i, j)| (u32::try_from(i).unwrap_or(u32::MAX), j))
            .unzip();
        let runs = run_jobs(&self.scenarios, &jobs, self.ticks, progress);
        index.into_iter().zip(runs).collect()
    }
}

/// A finished sweep: per point, its [`SweepResult`].
#[derive(Debug, Clone)]
pub struct GridResult {
    /// The description.
    pub meta: PlanMeta,
    /// Per point, in the grid's order.
    pub points: Vec<SweepResult>,
}

#[derive(Serialize)]
struct GridJson<'a> {
    scenario: &'a str,
    grid: &'a [String],
    points: Vec<PointJson<'a>>,
}

#[derive(Serialize)]
struct PointJson<'a> {
    values: &'a [String],
    result: &'a SweepResult,
}

/// The figures of the parameter table and plots: (file stem, heading, the figure).
type Figure = (&'static str, &'static str, fn(&VariantSummary) -> Interval);

/// The main figures, against the parameters.
pub(crate) const FIGURES: [Figure; 5] = [
    ("mean_trace", "mean trace (m²)", |v| v.mean_trace),
    ("rmse_m", "RMSE (m)", |v| v.rmse_m),
    ("in_zone_fraction", "in-zone fraction", |v| {
        v.in_zone_fraction
    }),
    ("jammed_fraction", "jammed fraction", |v| v.jammed_fraction),
    (
        "min_target_distance_m",
        "min distance to a target (m)",
        |v| v.min_target_distance_m,
    ),
];

impl GridResult {
    /// The result of `meta`'s sweep from every one of its runs, in job order.
    pub fn of(meta: PlanMeta, all: Vec<SweepRun>) -> GridResult {
        let per_point = meta.planners.len() * meta.runs;
        let mut all = all.into_iter();
        let points = (0..meta.points.len())
            .map(|p| {
                let runs: Vec<SweepRun> = all.by_ref().take(per_point).collect();
                summarize(
                    &meta.scenario,
                    &meta.planners,
                    meta.first_seed,
                    meta.runs,
                    meta.ticks[p],
                    runs,
                )
            })
            .collect();
        GridResult { meta, points }
    }

    /// Whether the sweep has a grid (`--set`).
    pub fn has_grid(&self) -> bool {
        !self.meta.keys.is_empty()
    }

    /// `key = value, …` of point `p`.
    fn label(&self, p: usize) -> String {
        self.meta
            .keys
            .iter()
            .zip(&self.meta.points[p])
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// `sweep.md`.
    pub fn markdown(&self) -> String {
        if !self.has_grid() {
            return self
                .points
                .first()
                .map(SweepResult::markdown)
                .unwrap_or_default();
        }
        let r0 = &self.points[0];
        let mut t = format!(
            "Sweep of {} over {}: {} points × {} seeds ({}..{}) per planner; mean ± 95 % CI.\n\n| {} | planner |",
            self.meta.scenario,
            self.meta.keys.join(", "),
            self.points.len(),
            r0.runs,
            r0.first_seed,
            r0.first_seed + r0.runs as u64,
            self.meta.keys.join(" | "),
        );
        for (_, heading, _) in FIGURES {
            t += &format!(" {heading} |");
        }
        t += &format!(
            "\n|{}\n",
            "---|".repeat(self.meta.keys.len() + 1 + FIGURES.len())
        );
        for (p, r) in self.points.iter().enumerate() {
            for v in &r.variants {
                t += &format!("| {} | {} |", self.meta.points[p].join(" | "), v.planner);
                for (_, _, f) in FIGURES {
                    let i = f(v);
                    t += &format!(" {:.4} ± {:.4} |", i.mean, i.half_width);
                }
                t += "\n";
            }
        }
        for (p, r) in self.points.iter().enumerate() {
            t += &format!("\n## {}\n\n{}", self.label(p), r.markdown());
        }
        t
    }

    /// `sweep.json` (NaN as null).
    pub fn to_json(&self) -> String {
        if !self.has_grid() {
            return self
                .points
                .first()
                .map(SweepResult::to_json)
                .unwrap_or_default();
        }
        let doc = GridJson {
            scenario: &self.meta.scenario,
            grid: &self.meta.keys,
            points: self
                .meta
                .points
                .iter()
                .zip(&self.points)
                .map(|(values, result)| PointJson { values, result })
                .collect(),
        };
        serde_json::to_string_pretty(&doc).unwrap_or_default()
    }

    /// Writes `sweep.json`, `sweep.md`, `runs.csv` and, with a grid, the figures' plots into
    /// `out` (which must exist).
    pub fn write(&self, out: &Path) -> io::Result<()> {
        std::fs::write(out.join("sweep.json"), self.to_json() + "\n")?;
        std::fs::write(out.join("sweep.md"), self.markdown())?;
        write_runs_csv(
            &out.join("runs.csv"),
            &self.meta.keys,
            self.meta
                .points
                .iter()
                .zip(&self.points)
                .flat_map(|(values, r)| r.all.iter().map(move |run| (values.as_slice(), run))),
        )?;
        if self.has_grid() {
            crate::study::sweep_plot::figures(out, self)
                .map_err(|e| io::Error::other(e.to_string()))?;
        }
        Ok(())
    }
}

/// `runs.csv`: one row per run, after one column per grid key.
pub fn write_runs_csv<'a>(
    path: &Path,
    keys: &[String],
    rows: impl Iterator<Item = (&'a [String], &'a SweepRun)>,
) -> io::Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    let mut head: Vec<&str> = keys.iter().map(String::as_str).collect();
    head.extend([
        "planner",
        "seed",
        "mean_trace",
        "rmse_m",
        "mse_over_trace",
        "share_beyond_99",
        "ticks_in_sensing_disc",
        "ticks_jammed",
        "ticks",
        "min_distance_to_zone_mean_m",
        "max_risk_over_bound_solved",
        "solved",
        "turns_over_90_share",
        "accel_p99_mps2",
        "accel_peak_mps2",
        "accel_within_limit_share",
        "min_target_distance_m",
        "path_length_mean_m",
        "share_at_speed_limit",
        "share_at_accel_limit",
        "share_beyond_standoff",
        "share_below_half_standoff",
        "jammed_robot_share",
        "jammed_again",
        "longest_jammed_spell",
        "stuck_events",
        "error",
    ]);
    w.write_record(&head)?;
    // A figure about a limit the scenario does not set is empty.
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
    for (values, r) in rows {
        let m = r.metrics.as_ref();
        let num =
            |f: &dyn Fn(&crate::report::metrics::RunMetrics) -> String| m.map_or(String::new(), f);
        let mut record: Vec<String> = values.to_vec();
        record.extend([
            r.planner.to_string(),
            r.seed.to_string(),
            num(&|m| format!("{:.6}", m.mean_trace)),
            num(&|m| format!("{:.4}", m.rmse_m)),
            num(&|m| format!("{:.4}", m.mse_over_trace)),
            num(&|m| format!("{:.6}", m.share_beyond_99)),
            num(&|m| m.ticks_in_sensing_disc.to_string()),
            num(&|m| m.ticks_jammed.to_string()),
            num(&|m| m.ticks.to_string()),
            num(&|m| format!("{:.4}", m.min_distance_to_zone_mean_m)),
            num(&|m| format!("{:.4}", m.max_risk_over_bound_solved)),
            num(&|m| m.solved().to_string()),
            num(&|m| format!("{:.6}", m.turns_over_90_share)),
            num(&|m| format!("{:.4}", m.accel_p99_mps2)),
            num(&|m| format!("{:.4}", m.accel_peak_mps2)),
            num(&|m| opt(m.accel_within_limit_share)),
            num(&|m| format!("{:.4}", m.min_target_distance_m)),
            num(&|m| format!("{:.4}", m.path_length_mean_m)),
            num(&|m| format!("{:.6}", m.share_at_speed_limit)),
            num(&|m| opt(m.share_at_accel_limit)),
            num(&|m| opt(m.share_beyond_standoff)),
            num(&|m| opt(m.share_below_half_standoff)),
            num(&|m| format!("{:.6}", m.run_risk.jammed_share)),
            num(&|m| opt(m.run_risk.jammed_again)),
            num(&|m| m.run_risk.longest_jammed_spell.to_string()),
            num(&|m| m.run_risk.stuck_events.to_string()),
            r.error.clone().unwrap_or_default(),
        ]);
        w.write_record(&record)?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::grid::Setting;

    #[test]
    fn a_plan_validates_every_point_before_running_and_orders_its_jobs() {
        let base = Scenario::builtin_text("fig3").unwrap();
        let grid = Grid(vec!["w_control=0.002,0.02".parse::<Setting>().unwrap()]);
        let plan = SweepPlan::new(
            base,
            &grid,
            &[PlannerKind::RiskAware, PlannerKind::RiskNeutral],
            5,
            3,
            Some(10),
        )
        .unwrap();
        assert_eq!(plan.meta.points, [["0.002"], ["0.02"]]);
        assert_eq!(plan.meta.ticks, [10, 10]);
        let jobs = plan.meta.jobs();
        assert_eq!(jobs.len(), 2 * 2 * 3);
        assert_eq!(
            (jobs[0].point, jobs[0].planner, jobs[0].seed),
            (0, PlannerKind::RiskAware, 5)
        );
        assert_eq!(
            (jobs[3].point, jobs[3].planner, jobs[3].seed),
            (0, PlannerKind::RiskNeutral, 5)
        );
        assert_eq!((jobs[6].point, jobs[6].seed), (1, 5));
        let bad = Grid(vec!["w_control=0.1,-1".parse::<Setting>().unwrap()]);
        let e = SweepPlan::new(base, &bad, &[PlannerKind::RiskAware], 0, 1, None).unwrap_err();
        assert!(e.contains("w_control = -1"), "{e}");
    }
}
