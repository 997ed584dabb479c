//! Experiments: a base scenario run in several rows, each row changing a few of its fields. The
//! built-in ones reproduce the paper's Fig. 2 and Fig. 3 (`scenarios/experiments/`).
//!
//! ```toml
//! name = "fig2"
//! title = "Fig. 2: …"
//! scenario = "fig2"            # a built-in scenario (`vigil scenarios`), or a scenario file
//!                              # relative to this one (`my-scenario.toml`)
//! snapshots = [10.0, 20.0, 30.0] # the figure's columns (s)
//! set = { formulation = "paper" } # optional: changes for every row, before the row's own
//!
//! [[rows]]
//! label = "Σ = 0.05 I, ε₁ = 0.02"
//!
//! [[rows]]
//! label = "Σ = 0.2 I"
//! set = { "sensing_zones.0.cov" = [[0.2, 0.0], [0.0, 0.2]] }
//! ```
//!
//! A key of `set` is a dotted path into the scenario: a table's field by name, an array's
//! element by index. The value replaces what is there, or adds the field if the table has
//! none (a field the scenario left at its default). The row's scenario is then parsed and
//! validated like any scenario file. An error names the row, the key, and the scenario field.

use std::fmt;
use std::fs;
use std::io;
use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::report::metrics::{run_inproc, RunMetrics};
use crate::report::output::write_all;
use crate::report::plot;
use crate::risk::baseline::PlannerKind;
use crate::scenario::{Scenario, ScenarioError};
use crate::session::{RunLog, RunOptions};
use crate::study::set_path;

/// The built-in experiments: (name, TOML text). Also in `scenarios/experiments/`.
pub const BUILTIN_EXPERIMENTS: &[(&str, &str)] = &[
    (
        "fig2",
        include_str!("../../../scenarios/experiments/fig2.toml"),
    ),
    (
        "fig3",
        include_str!("../../../scenarios/experiments/fig3.toml"),
    ),
];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExperimentFile {
    name: String,
    title: String,
    scenario: String,
    snapshots: Vec<f64>,
    #[serde(default)]
    set: toml::Table,
    rows: Vec<RowFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RowFile {
    label: String,
    #[serde(default)]
    set: toml::Table,
}

/// An experiment, loaded and validated.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// Short name (the default output folder is `runs/experiment-<name>/`).
    pub name: String,
    /// The figure's title.
    pub title: String,
    /// The snapshot times of the figure's columns (s).
    pub snapshots: Vec<f64>,
    /// The rows.
    pub rows: Vec<Row>,
}

/// One row: a label and its scenario.
#[derive(Debug, Clone)]
pub struct Row {
    /// What the row changes.
    pub label: String,
    /// The base scenario with the row's changes (named `<experiment>-row<i>`, from 1).
    pub scenario: Scenario,
}

/// Why an experiment file was refused.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentError {
    /// Where: `rows[1].set."sensing_zones.0.cov"`, or a field of the experiment file.
    pub path: String,
    /// Why.
    pub reason: String,
}

impl fmt::Display for ExperimentError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.path.is_empty() {
            f.write_str(&self.reason)
        } else {
            write!(f, "{}: {}", self.path, self.reason)
        }
    }
}

impl std::error::Error for ExperimentError {}

fn err(path: impl Into<String>, reason: impl Into<String>) -> ExperimentError {
    ExperimentError {
        path: path.into(),
        reason: reason.into(),
    }
}

/// The base scenario's text: a built-in one by name, else the file `name` relative to `dir`.
fn base_scenario_text(name: &str, dir: Option<&Path>) -> Result<String, ExperimentError> {
    if let Some(text) = Scenario::builtin_text(name) {
        return Ok(text.to_string());
    }
    let Some(dir) = dir else {
        return Err(err(
            "scenario",
            format!("{name:?} is not a built-in scenario"),
        ));
    };
    let path = dir.join(name);
    std::fs::read_to_string(&path).map_err(|e| {
        err(
            "scenario",
            format!(
                "{name:?} is neither a built-in scenario nor a readable file ({}: {e})",
                path.display()
            ),
        )
    })
}

impl Experiment {
    /// Parses an experiment whose base scenario is a built-in one, and builds every row's
    /// scenario.
    pub fn from_toml(text: &str) -> Result<Experiment, ExperimentError> {
        Self::from_toml_in(text, None)
    }

    /// Parses an experiment file read from folder `dir`: its base `scenario` is a built-in
    /// name, or else a scenario file, relative to `dir` (or absolute).
    pub fn from_toml_in(text: &str, dir: Option<&Path>) -> Result<Experiment, ExperimentError> {
        let de = toml::Deserializer::parse(text).map_err(|e| err("", e.to_string()))?;
        let file: ExperimentFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            err(path, e.into_inner().to_string())
        })?;
        let base_text = base_scenario_text(&file.scenario, dir)?;
        let base: toml::Table = toml::from_str(&base_text)
            .map_err(|e| err("scenario", format!("{}: {e}", file.scenario)))?;
        if file.rows.is_empty() {
            return Err(err("rows", "at least one row is needed"));
        }
        if file.snapshots.is_empty() || !file.snapshots.iter().all(|t| *t > 0.0) {
            return Err(err("snapshots", "need one or more times > 0 (s)"));
        }
        let rows = file
            .rows
            .into_iter()
            .enumerate()
            .map(|(i, row)| {
                let mut table = base.clone();
                for (key, value) in file.set.clone() {
                    set_path(&mut table, &key, value)
                        .map_err(|e| err(format!("set.{key:?}"), e))?;
                }
                for (key, value) in row.set {
                    set_path(&mut table, &key, value)
                        .map_err(|e| err(format!("rows[{i}].set.{key:?}"), e))?;
                }
                table.insert(
                    "name".into(),
                    toml::Value::String(format!("{}-row{}", file.name, i + 1)),
                );
                let text = toml::to_string(&table)
                    .map_err(|e| err(format!("rows[{i}].set"), e.to_string()))?;
                let scenario = Scenario::from_toml(&text).map_err(|e| {
                    let (path, reason) = match e {
                        ScenarioError::Parse { path, reason }
                        | ScenarioError::Invalid { path, reason } => (path, reason),
                    };
                    err(format!("rows[{i}] ({}): {path}", row.label), reason)
                })?;
                Ok(Row {
                    label: row.label,
                    scenario,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Experiment {
            name: file.name,
            title: file.title,
            snapshots: file.snapshots,
            rows,
        })
    }

    /// A built-in experiment by name.
    pub fn builtin(name: &str) -> Option<Result<Experiment, ExperimentError>> {
        BUILTIN_EXPERIMENTS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, text)| Experiment::from_toml(text))
    }

    /// Runs every row (in parallel, in-process f64 planner) with one planner and seed.
    pub fn run(&self, planner: PlannerKind, seed: Option<u64>) -> Result<Vec<RowRun>, String> {
        self.rows
            .par_iter()
            .map(|row| {
                let mut opts = RunOptions::for_scenario(&row.scenario);
                opts.planner = planner;
                if let Some(seed) = seed {
                    opts.seed = seed;
                }
                let log =
                    run_inproc(&row.scenario, &opts).map_err(|e| format!("{}: {e}", row.label))?;
                let metrics = RunMetrics::of(&log, &row.scenario);
                Ok(RowRun {
                    label: row.label.clone(),
                    scenario: row.scenario.clone(),
                    log,
                    metrics,
                })
            })
            .collect()
    }
}

/// One row's run.
#[derive(Debug, Clone)]
pub struct RowRun {
    /// The row's label.
    pub label: String,
    /// Its scenario.
    pub scenario: Scenario,
    /// The run.
    pub log: RunLog,
    /// Its figures.
    pub metrics: RunMetrics,
}

/// A row of `table.csv` and `table.md`.
#[derive(Debug, Serialize)]
struct TableRow<'a> {
    row: usize,
    label: &'a str,
    planner: String,
    seed: u64,
    min_distance_to_zone_mean_m: f64,
    mean_distance_to_zone_mean_m: f64,
    min_gap_to_zone_disc_m: f64,
    mean_trace: f64,
    rmse_m: f64,
    share_beyond_99: f64,
    ticks_attacked: u32,
    ticks: u32,
    solved: u32,
    max_risk_over_bound: f64,
    even_split_last_half: f64,
    turns_over_90_share: f64,
    accel_p99_mps2: f64,
    accel_peak_mps2: f64,
    accel_within_limit_share: Option<f64>,
    min_target_distance_m: f64,
    path_length_mean_m: f64,
    share_at_speed_limit: f64,
    share_at_accel_limit: Option<f64>,
    share_beyond_standoff: Option<f64>,
    share_below_half_standoff: Option<f64>,
}

/// The results table in Markdown.
pub fn markdown_table(exp: &Experiment, runs: &[RowRun]) -> String {
    let mut t = format!(
        "{}\n\n| row | label | min distance to zone mean (m) | mean distance (m) | min gap to zone disc (m) | mean trace (m²) | RMSE (m) | beyond 99 % | ticks attacked | solved | max exact risk / bound | even split (last half) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        exp.title
    );
    for (i, r) in runs.iter().enumerate() {
        let m = &r.metrics;
        t += &format!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.4} | {:.3} | {:.3} | {} | {}/{} | {:.3} | {:.2} |\n",
            i + 1,
            r.label,
            m.min_distance_to_zone_mean_m,
            m.mean_distance_to_zone_mean_m,
            m.min_gap_to_zone_disc_m,
            m.mean_trace,
            m.rmse_m,
            m.share_beyond_99,
            m.ticks_attacked,
            m.solved(),
            m.ticks,
            m.max_risk_over_bound_solved,
            m.even_split_last_half,
        );
    }
    t += "\nMotion (shares are fractions of the robot-ticks; turns, of the moving pairs of ticks; `-`: the scenario sets no such limit):\n\n\
          | row | turns > 90° | accel p99 (m/s²) | accel peak (m/s²) | min distance to a target (m) | path length per robot (m) | at speed limit | at accel limit | within a_max | beyond standoff | below d_s/2 |\n\
          |---|---|---|---|---|---|---|---|---|---|---|\n";
    let opt = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.3}"));
    for (i, r) in runs.iter().enumerate() {
        let m = &r.metrics;
        t += &format!(
            "| {} | {:.3} | {:.2} | {:.2} | {:.3} | {:.2} | {:.3} | {} | {} | {} | {} |\n",
            i + 1,
            m.turns_over_90_share,
            m.accel_p99_mps2,
            m.accel_peak_mps2,
            m.min_target_distance_m,
            m.path_length_mean_m,
            m.share_at_speed_limit,
            opt(m.share_at_accel_limit),
            opt(m.accel_within_limit_share),
            opt(m.share_beyond_standoff),
            opt(m.share_below_half_standoff),
        );
    }
    if let Some(r) = runs.first() {
        t += &format!(
            "\nPlanner {}, seed {}, {} ticks of {} s per row.\n",
            r.log.planner, r.log.seed, r.metrics.ticks, r.log.dt
        );
    }
    t
}

/// The files `write` puts into the experiment's folder.
pub const FILES: &[&str] = &["figure.png", "figure.svg", "table.md", "table.csv"];

/// Writes the figure (`figure.png` and `figure.svg`, rows × snapshots), the table (`table.md`, `table.csv`)
/// and every row's own run outputs (`row<i>/`, as `vigil sil` writes them) into `dir`.
pub fn write(dir: &Path, exp: &Experiment, runs: &[RowRun]) -> io::Result<()> {
    fs::create_dir_all(dir)?;
    let rows: Vec<(&str, &RunLog, &Scenario)> = runs
        .iter()
        .map(|r| (r.label.as_str(), &r.log, &r.scenario))
        .collect();
    let title = match runs.first() {
        Some(r) => format!("{} · {} · seed {}", exp.title, r.log.planner, r.log.seed),
        None => exp.title.clone(),
    };
    plot::snapshot_grid(&dir.join("figure.png"), &title, &rows, &exp.snapshots)
        .map_err(|e| io::Error::other(e.to_string()))?;
    fs::write(dir.join("table.md"), markdown_table(exp, runs))?;
    let mut w = csv::Writer::from_path(dir.join("table.csv")).map_err(io::Error::other)?;
    for (i, r) in runs.iter().enumerate() {
        let m = &r.metrics;
        w.serialize(TableRow {
            row: i + 1,
            label: &r.label,
            planner: r.log.planner.to_string(),
            seed: r.log.seed,
            min_distance_to_zone_mean_m: m.min_distance_to_zone_mean_m,
            mean_distance_to_zone_mean_m: m.mean_distance_to_zone_mean_m,
            min_gap_to_zone_disc_m: m.min_gap_to_zone_disc_m,
            mean_trace: m.mean_trace,
            rmse_m: m.rmse_m,
            share_beyond_99: m.share_beyond_99,
            ticks_attacked: m.ticks_attacked,
            ticks: m.ticks,
            solved: m.solved(),
            max_risk_over_bound: m.max_risk_over_bound_solved,
            even_split_last_half: m.even_split_last_half,
            turns_over_90_share: m.turns_over_90_share,
            accel_p99_mps2: m.accel_p99_mps2,
            accel_peak_mps2: m.accel_peak_mps2,
            accel_within_limit_share: m.accel_within_limit_share,
            min_target_distance_m: m.min_target_distance_m,
            path_length_mean_m: m.path_length_mean_m,
            share_at_speed_limit: m.share_at_speed_limit,
            share_at_accel_limit: m.share_at_accel_limit,
            share_beyond_standoff: m.share_beyond_standoff,
            share_below_half_standoff: m.share_below_half_standoff,
        })
        .map_err(io::Error::other)?;
    }
    w.flush()?;
    for (i, r) in runs.iter().enumerate() {
        write_all(&dir.join(format!("row{}", i + 1)), &r.log, &r.scenario)?;
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::float_cmp, reason = "a row copies the fields it does not set")]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_experiment_loads_with_three_rows() {
        for (name, _) in BUILTIN_EXPERIMENTS {
            let e = Experiment::builtin(name)
                .unwrap()
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(e.rows.len(), 3, "{name}");
            assert_eq!(e.snapshots.len(), 3, "{name}");
        }
    }

    #[test]
    fn a_row_changes_exactly_the_fields_it_sets() {
        let e = Experiment::builtin("fig2").unwrap().unwrap();
        let (a, b) = (&e.rows[0].scenario, &e.rows[1].scenario);
        assert_ne!(
            a.mission.sensing_zones[0].cov,
            b.mission.sensing_zones[0].cov
        );
        assert_eq!(
            a.mission.sensing_zones[0].eps,
            b.mission.sensing_zones[0].eps
        );
        assert_eq!(a.robots.len(), b.robots.len());
        assert_eq!(a.targets[0].position, b.targets[0].position);
    }

    fn with_row(set: &str) -> Result<Experiment, ExperimentError> {
        Experiment::from_toml(&format!(
            "name = \"x\"\ntitle = \"t\"\nscenario = \"fig2\"\nsnapshots = [1.0]\n\
             [[rows]]\nlabel = \"r\"\nset = {{ {set} }}\n"
        ))
    }

    #[test]
    fn a_bad_row_is_refused_with_the_row_the_key_and_the_field() {
        let e = with_row("\"sensing_zones.0.eps\" = 0.7").unwrap_err();
        assert!(e.path.starts_with("rows[0]"), "{e}");
        assert!(e.to_string().contains("sensing_zones[0].eps"), "{e}");
        let e = with_row("\"sensing_zones.3.eps\" = 0.01").unwrap_err();
        assert_eq!(e.path, "rows[0].set.\"sensing_zones.3.eps\"", "{e}");
        let e = with_row("\"nonsense\" = 1").unwrap_err();
        assert!(e.to_string().contains("nonsense: unknown field"), "{e}");
        let e = with_row("\"nonsense.deeper\" = 1").unwrap_err();
        assert!(e.to_string().contains("nonsense: unknown field"), "{e}");
        // A table the scenario does not have is added: fig2 has no `[limits]`.
        assert!(with_row("\"limits.accel\" = 1.0").is_ok());
        let e = with_row("\"limits.nonsense\" = 1").unwrap_err();
        assert!(e.to_string().contains("nonsense"), "{e}");
        let e = with_row("\"dt\" = \"fast\"").unwrap_err();
        assert!(e.to_string().contains("dt"), "{e}");
        assert!(with_row("\"sensing_zones.0.eps\" = 0.01").is_ok());
    }

    #[test]
    fn an_unknown_base_scenario_is_refused() {
        let e = Experiment::from_toml(
            "name = \"x\"\ntitle = \"t\"\nscenario = \"nope\"\nsnapshots = [1.0]\n[[rows]]\nlabel = \"r\"\n",
        )
        .unwrap_err();
        assert_eq!(e.path, "scenario");
    }
}
