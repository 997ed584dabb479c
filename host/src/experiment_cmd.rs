//! `vigil experiment fig2|fig3`: the paper's experiments, three rows each, with a figure and a
//! results table (`hil_sim::study::experiment`).

use std::path::{Path, PathBuf};

use clap::Args;
use hil_sim::risk::baseline::PlannerKind;
use hil_sim::study::experiment::{markdown_table, write, Experiment, BUILTIN_EXPERIMENTS};

use crate::sil::{load_named, SilError};

/// `vigil experiment` arguments.
#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// A built-in experiment (`fig2`, `fig3`) or an experiment file (TOML).
    pub experiment: String,
    /// Output folder; default `runs/experiment-<name>/` (`-<planner>` appended for a
    /// baseline), or `….2`, … when that holds an earlier run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an `--out` folder that already holds files.
    #[arg(long)]
    pub force: bool,
    /// Seed for every row (default: the base scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The planner: `risk-aware`, `risk-neutral` or `worst-case`.
    #[arg(long, value_name = "KIND", default_value_t = PlannerKind::RiskAware)]
    pub planner: PlannerKind,
}

/// A built-in experiment by name, or an experiment file, whose base scenario may be a file
/// relative to it.
fn load(arg: &str) -> Result<Experiment, String> {
    let dir = Path::new(arg).parent().map(Path::to_path_buf);
    load_named(
        arg,
        "experiment",
        |text| Experiment::from_toml_in(text, dir.as_deref()),
        Experiment::builtin,
        BUILTIN_EXPERIMENTS,
    )
}

/// Runs the experiment; returns the table and the output folder.
pub fn main(args: &ExperimentArgs) -> Result<(String, PathBuf), SilError> {
    let exp = load(&args.experiment).map_err(SilError::Scenario)?;
    let suffix = match args.planner {
        PlannerKind::RiskAware => String::new(),
        p => format!("-{p}"),
    };
    let out = crate::out_dir::resolve(
        args.out.as_deref(),
        PathBuf::from(format!("runs/experiment-{}{suffix}", exp.name)),
        args.force,
    )?;
    let runs = exp.run(args.planner, args.seed).map_err(SilError::Run)?;
    write(&out, &exp, &runs).map_err(|e| SilError::Run(format!("{}: {e}", out.display())))?;
    Ok((markdown_table(&exp, &runs), out))
}
