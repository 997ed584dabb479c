//! `vigil sweep`: Monte Carlo over seeds for one scenario and one or more planner variants
//! (`hil_sim::study::sweep`), in parallel, with a progress bar.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use hil_sim::risk::baseline::PlannerKind;
use hil_sim::scenario::Scenario;
use hil_sim::study::grid::{Grid, Setting};
use hil_sim::study::plan::{GridResult, SweepPlan};
use hil_sim::study::shard::{self, Shard, ShardFile, SHARD_FILE, SHARD_FORMAT};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::sil::{load_scenario, SilError};

/// `vigil sweep` arguments.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    /// `merge`: combine the shards of a sweep.
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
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
    /// A parameter to sweep: `KEY=V1,V2,…`, KEY a dotted path into the scenario
    /// (`w_control`, `limits.accel`, `sensing_zones.0.eps`), the values TOML. Repeat for a
    /// grid (the Cartesian product); every point runs every planner on the same seeds.
    #[arg(long, value_name = "KEY=V1,V2,…")]
    pub set: Vec<Setting>,
    /// Run only shard K of N (1 ≤ K ≤ N): the jobs whose index mod N is K − 1. Writes
    /// `shard.bin` for `vigil sweep merge`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
}

/// `vigil sweep merge`.
#[derive(Subcommand, Debug)]
pub enum SweepCommand {
    /// Merges the shards of one sweep (`--shard K/N` runs) into its sweep.md, sweep.json and
    /// runs.csv, the same bytes as the sweep run whole.
    Merge(MergeArgs),
}

/// `vigil sweep merge` arguments.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The shards' output folders, one per shard, in any order.
    #[arg(required = true, value_name = "DIR")]
    pub shards: Vec<PathBuf>,
    /// Output folder; default `runs/sweep-<scenario>/`, or `….2`, … when that holds an
    /// earlier sweep.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an `--out` folder that already holds files.
    #[arg(long)]
    pub force: bool,
}

/// The base scenario's TOML: the file `arg`, else the built-in scenario of that name.
fn scenario_text(arg: &str) -> Result<String, SilError> {
    // `load_scenario` first: it names the field of a file that does not parse or validate.
    load_scenario(arg).map_err(SilError::Scenario)?;
    if std::path::Path::new(arg).is_file() {
        std::fs::read_to_string(arg).map_err(|e| SilError::Scenario(format!("{arg}: {e}")))
    } else {
        Scenario::builtin_text(arg)
            .map(str::to_string)
            .ok_or_else(|| SilError::Scenario(format!("{arg}: not a built-in scenario")))
    }
}

/// Runs the sweep (or its shard, or merges shards), writes its outputs; returns the Markdown
/// table and the output folder.
pub fn main(args: &SweepArgs) -> Result<(String, PathBuf), SilError> {
    if let Some(SweepCommand::Merge(m)) = &args.command {
        return merge(m);
    }
    let text = scenario_text(&args.scenario)?;
    if args.runs == 0 {
        return Err(SilError::Scenario("--runs: must be at least 1".into()));
    }
    let mut planners = args.planner.clone();
    planners.dedup();
    let grid = Grid(args.set.clone());
    let plan = SweepPlan::new(&text, &grid, &planners, args.seed, args.runs, args.ticks)
        .map_err(SilError::Scenario)?;
    let default = match args.shard {
        Some(s) => format!("runs/sweep-{}-shard{}of{}", plan.meta.scenario, s.k, s.n),
        None => format!("runs/sweep-{}", plan.meta.scenario),
    };
    let out = crate::out_dir::resolve(args.out.as_deref(), PathBuf::from(default), args.force)?;
    let keep = |i: usize| args.shard.is_none_or(|s| s.holds(i));
    let total = (0..plan.meta.jobs().len()).filter(|&i| keep(i)).count() as u64;
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} runs {per_sec} {eta}")
            .map(|s| s.progress_chars("=> "))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(match args.shard {
        Some(s) => format!("sweep {} shard {s}", plan.meta.scenario),
        None => format!("sweep {}", plan.meta.scenario),
    });
    let runs = plan.run(&keep, &|| bar.inc(1));
    bar.finish_and_clear();

    let io = |e: std::io::Error| SilError::Run(format!("{}: {e}", out.display()));
    std::fs::create_dir_all(&out).map_err(io)?;
    let failed = runs.iter().filter(|(_, r)| r.metrics.is_none()).count();
    if failed > 0 {
        eprintln!("warning: {failed} runs failed; their errors are in runs.csv");
    }
    if let Some(shard) = args.shard {
        let n = runs.len();
        ShardFile {
            format: SHARD_FORMAT,
            meta: plan.meta,
            k: u32::try_from(shard.k).unwrap_or(u32::MAX),
            n: u32::try_from(shard.n).unwrap_or(u32::MAX),
            runs,
        }
        .write(&out)
        .map_err(io)?;
        let note = format!(
            "Shard {shard}: {n} runs in {}/{SHARD_FILE} (and runs.csv). Merge the {} shards with \
             `vigil sweep merge DIR…`.\n",
            out.display(),
            shard.n
        );
        return Ok((note, out));
    }
    let result = GridResult::of(plan.meta, runs.into_iter().map(|(_, r)| r).collect());
    result.write(&out).map_err(io)?;
    Ok((result.markdown(), out))
}

/// `vigil sweep merge`.
fn merge(m: &MergeArgs) -> Result<(String, PathBuf), SilError> {
    let result = shard::merge(&m.shards).map_err(|e| SilError::Scenario(e.to_string()))?;
    let out = crate::out_dir::resolve(
        m.out.as_deref(),
        PathBuf::from(format!("runs/sweep-{}", result.meta.scenario)),
        m.force,
    )?;
    let io = |e: std::io::Error| SilError::Run(format!("{}: {e}", out.display()));
    std::fs::create_dir_all(&out).map_err(io)?;
    result.write(&out).map_err(io)?;
    Ok((result.markdown(), out))
}
