//! `host sweep`: Monte Carlo over seeds for one scenario and one or more planner variants
//! (`hil_sim::study::sweep`), in parallel, with a progress bar.

use std::path::PathBuf;

use clap::Args;
use hil_sim::risk::baseline::PlannerKind;
use hil_sim::study::sweep::sweep;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::sil::{load_scenario, SilError};

/// `host sweep` arguments.
#[derive(Args, Debug)]
pub struct SweepArgs {
    /// A scenario file (TOML) or a built-in scenario's name.
    #[arg(long, default_value = "fig2")]
    pub scenario: String,
    /// Seeds per planner.
    #[arg(long, default_value_t = 200)]
    pub runs: usize,
    /// The first seed; the sweep runs seeds FIRST .. FIRST + runs.
    #[arg(long, value_name = "FIRST", default_value_t = 0)]
    pub seed: u64,
    /// Ticks per run (default: the scenario's), at least 1.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub ticks: Option<u32>,
    /// Planner variants, comma-separated (every variant runs on the same seeds).
    #[arg(
        long,
        value_name = "KIND,…",
        value_delimiter = ',',
        default_value = "risk-aware,risk-neutral,worst-case"
    )]
    pub planner: Vec<PlannerKind>,
    /// Output folder; default `runs/sweep-<scenario>/`, or `….2`, … when that holds an
    /// earlier sweep.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an `--out` folder that already holds files.
    #[arg(long)]
    pub force: bool,
}

/// Runs the sweep, writes `sweep.json`, `sweep.md` and `runs.csv`; returns the Markdown table
/// and the output folder.
pub fn main(args: &SweepArgs) -> Result<(String, PathBuf), SilError> {
    let s = load_scenario(&args.scenario).map_err(SilError::Scenario)?;
    if args.runs == 0 {
        return Err(SilError::Scenario("--runs: must be at least 1".into()));
    }
    if args.ticks == Some(0) {
        return Err(SilError::Scenario("--ticks: must be at least 1".into()));
    }
    let mut planners = args.planner.clone();
    planners.dedup();
    let out = crate::out_dir::resolve(
        args.out.as_deref(),
        PathBuf::from(format!("runs/sweep-{}", s.name)),
        args.force,
    )?;
    let total = (args.runs * planners.len()) as u64;
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} runs {per_sec} {eta}")
            .map(|s| s.progress_chars("=> "))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(format!("sweep {}", s.name));
    let result = sweep(&s, &planners, args.seed, args.runs, args.ticks, &|| {
        bar.inc(1)
    });
    bar.finish_and_clear();

    let io = |e: std::io::Error| SilError::Run(format!("{}: {e}", out.display()));
    std::fs::create_dir_all(&out).map_err(io)?;
    std::fs::write(out.join("sweep.json"), result.to_json() + "\n").map_err(io)?;
    let table = result.markdown();
    std::fs::write(out.join("sweep.md"), &table).map_err(io)?;
    let mut w = csv::Writer::from_path(out.join("runs.csv"))
        .map_err(|e| SilError::Run(format!("{}: {e}", out.display())))?;
    let csv_err = |e: csv::Error| SilError::Run(format!("{}: {e}", out.display()));
    w.write_record([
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
        "error",
    ])
    .map_err(csv_err)?;
    // A figure about a limit the scenario does not set is empty.
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
    for r in &result.all {
        let m = r.metrics.as_ref();
        let num = |f: &dyn Fn(&hil_sim::report::metrics::RunMetrics) -> String| {
            m.map_or(String::new(), f)
        };
        w.write_record([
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
            r.error.clone().unwrap_or_default(),
        ])
        .map_err(csv_err)?;
    }
    w.flush().map_err(io)?;
    let failed: usize = result.variants.iter().map(|v| v.failed).sum();
    if failed > 0 {
        eprintln!("warning: {failed} runs failed; their errors are in runs.csv");
    }
    Ok((table, out))
}
