//! `vigil plot RUN [--from T] [--to T] [--out DIR] [--animate]`: redraws a run folder's
//! figures (`trajectories`, `trace`, PNG and SVG) from its files
//! ([`hil_sim::report::run_folder`]), or writes an animated GIF of it (`run.gif`).

use std::path::{Path, PathBuf};

use clap::Args;
use hil_sim::report::plot;
use hil_sim::report::run_folder::{RunFolder, TimeRange};

use crate::sil::SilError;

/// `vigil plot`'s arguments.
#[derive(Args, Debug)]
pub struct PlotArgs {
    /// The run folder (what `vigil sil` or `vigil hil` wrote: scenario.toml, run.json,
    /// ticks.csv, targets.csv).
    pub run: PathBuf,
    /// Draw from this time on (s).
    #[arg(long, value_name = "T")]
    pub from: Option<f64>,
    /// Draw up to this time (s).
    #[arg(long, value_name = "T")]
    pub to: Option<f64>,
    /// Where to write the figures; default the run folder itself, or `RUN/t<from>-<to>/` with
    /// `--from` or `--to` (the run's own figures are kept).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write `run.gif`, an animation of the run (at most 120 frames, 0.1 s each), instead of
    /// the still figures.
    #[arg(long)]
    pub animate: bool,
}

/// The default output folder: the run's, or a sub-folder named after the range.
fn default_out(run: &Path, range: TimeRange) -> PathBuf {
    if range == TimeRange::default() {
        return run.to_path_buf();
    }
    let side = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v}"));
    run.join(format!("t{}-{}", side(range.from), side(range.to)))
}

/// Redraws; returns what was written, one line per file.
pub fn main(args: &PlotArgs) -> Result<String, SilError> {
    let range = TimeRange {
        from: args.from,
        to: args.to,
    };
    let refused = |e: hil_sim::report::run_folder::FolderError| SilError::Scenario(e.to_string());
    let folder = RunFolder::open(&args.run).map_err(refused)?;
    let run = folder.read(range).map_err(refused)?;
    if run.ticks.is_empty() {
        return Err(SilError::Scenario(format!(
            "{}: no whole tick in the range to draw",
            args.run.display()
        )));
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| default_out(&args.run, range));
    std::fs::create_dir_all(&out).map_err(|e| SilError::Run(format!("{}: {e}", out.display())))?;
    let failed = |e: plot::Error| SilError::Run(format!("{}: {e}", out.display()));
    let mut said = String::new();
    if args.animate {
        let path = out.join("run.gif");
        let frames = plot::animate::gif(&path, &run).map_err(failed)?;
        said += &format!(
            "{} ({frames} frames of {} drawn ticks)\n",
            path.display(),
            run.ticks.len()
        );
    } else {
        for (name, draw) in [
            (
                "trajectories.png",
                plot::trajectories_of as fn(&Path, &plot::PlotRun<'_>) -> _,
            ),
            ("trace.png", plot::traces_of),
        ] {
            let path = out.join(name);
            draw(&path, &run).map_err(failed)?;
            said += &format!(
                "{}\n{}\n",
                path.display(),
                path.with_extension("svg").display()
            );
        }
    }
    Ok(format!(
        "{said}({} of {} ticks read drawn)",
        run.ticks.len(),
        run.ticks_run
    ))
}
