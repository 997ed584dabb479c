//! `vigil`: the command line (package `host`).
//!
//! - `vigil solve PROBLEM.json` solves one tick's problem offline and prints JSON;
//! - `vigil sil` runs a scenario in the loop with the planner (pty, in-process or a board);
//! - `vigil hil` runs a scenario with the firmware: under QEMU (`--qemu`) or on a board (`--port`);
//! - `vigil planner --port DEV --key FILE` is the planner's tick loop on a serial device or pty;
//! - `vigil key new FILE`, `vigil key record FILE --out REC` make a team key and its firmware record;
//! - `vigil experiment fig2|fig3` runs the paper's experiments (three rows, a figure, a table);
//! - `vigil sweep` runs a Monte Carlo over seeds for one or more planner variants;
//! - `vigil plot RUN` redraws a run folder's figures (`--animate`: a GIF);
//! - `vigil scenarios` lists the built-in scenarios and experiments.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod experiment_cmd;
mod hil;
mod key_cmd;
mod out_dir;
mod planner_cmd;
mod plot_cmd;
mod run_out;
mod sil;
mod solve;
mod sweep_cmd;

#[derive(Parser)]
#[command(
    name = "vigil",
    version,
    about = "vigil: risk-aware multi-robot target tracking"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve one tick's problem from a JSON file and print the result as JSON.
    Solve {
        /// The problem file (format: README.md, "vigil solve"); `-` reads standard input.
        problem: PathBuf,
    },
    /// Run a scenario in the loop with the planner; write summary, logs and plots.
    Sil(sil::SilArgs),
    /// Run a scenario with the firmware in the loop: under QEMU (--qemu) or on a board (--port).
    Hil(hil::HilArgs),
    /// Serve the planner's tick loop on a serial device or pseudo-terminal.
    Planner {
        /// The device (e.g. /dev/pts/3, /dev/ttyUSB0).
        #[arg(long)]
        port: String,
        /// Baud rate.
        #[arg(long, default_value_t = 115_200)]
        baud: u32,
        /// Run the planner in f32, as on the MCU.
        #[arg(long)]
        f32: bool,
        /// The team key (`--key FILE` or `--insecure`; one is required).
        #[command(flatten)]
        key: key_cmd::KeyArgs,
    },
    /// Team keys: a new key file, or the firmware's key record of one.
    Key {
        #[command(subcommand)]
        action: key_cmd::KeyAction,
    },
    /// Run one of the paper's experiments (three rows of a scenario): a figure and a table.
    Experiment(experiment_cmd::ExperimentArgs),
    /// Monte Carlo over seeds, per planner variant: mean ± 95 % CI of the figures.
    Sweep(sweep_cmd::SweepArgs),
    /// Redraw a run folder's figures (PNG and SVG), over a time range, or animate it (GIF).
    Plot(plot_cmd::PlotArgs),
    /// List the built-in scenarios and experiments, or print one's TOML (`scenarios show NAME`).
    Scenarios {
        #[command(subcommand)]
        action: Option<ScenariosAction>,
    },
    /// Print a completion script for SHELL (bash, zsh, fish, elvish, powershell), e.g.
    /// `vigil completions bash > ~/.local/share/bash-completion/completions/vigil`.
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
}

/// Writes `text` and a newline to stdout. A closed stdout (`vigil solve … | head`) ends the
/// program quietly instead of panicking as `println!` would.
fn out_line(text: &str) -> ExitCode {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: writing the output: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The end of `vigil sil` and `vigil hil`: the summary table, or the error and its exit code.
fn finish(result: Result<(hil_sim::report::output::Summary, PathBuf), sil::SilError>) -> ExitCode {
    match result {
        Ok((summary, out)) => match out_line(&sil::table(&summary, &out)) {
            code if code == ExitCode::SUCCESS && summary.interrupted => {
                ExitCode::from(run_out::EXIT_INTERRUPTED)
            }
            code => code,
        },
        Err(sil::SilError::Scenario(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        Err(sil::SilError::Run(e)) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The end of `vigil experiment` and `vigil sweep`: the table and where the files are.
fn finish_table(result: Result<(String, PathBuf), sil::SilError>) -> ExitCode {
    match result {
        Ok((table, out)) => out_line(&format!("{table}\noutputs: {}", out.display())),
        Err(e) => finish(Err(e)),
    }
}

/// `vigil scenarios` actions.
#[derive(Subcommand)]
enum ScenariosAction {
    /// Print a built-in scenario's TOML (or an experiment's, with `--experiment`), to copy
    /// and edit.
    Show {
        /// Its name (`vigil scenarios` lists them).
        name: String,
        /// The experiment of that name (fig2 and fig3 are both a scenario and an experiment).
        #[arg(long)]
        experiment: bool,
    },
}

/// The TOML text of the built-in scenario (or experiment) `name`.
fn builtin_text(name: &str, experiment: bool) -> Option<&'static str> {
    if experiment {
        hil_sim::study::experiment::BUILTIN_EXPERIMENTS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
    } else {
        hil_sim::scenario::Scenario::builtin_text(name)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Solve { problem } => match solve::run(&problem) {
            Ok(out) => {
                let text = serde_json::to_string_pretty(&out).expect("output serialises");
                match out_line(&text) {
                    // The answer is printed either way; the exit code says no command
                    // satisfies every constraint.
                    code if code == ExitCode::SUCCESS && out.status == "Infeasible" => {
                        ExitCode::from(solve::EXIT_INFEASIBLE)
                    }
                    code => code,
                }
            }
            Err(e) => {
                eprintln!("error: {}: {e}", problem.display());
                ExitCode::from(2)
            }
        },
        Command::Completions { shell } => {
            let mut cmd = <Cli as clap::CommandFactory>::command();
            let name = cmd.get_name().to_string();
            clap_complete::generate(shell, &mut cmd, name, &mut std::io::stdout());
            ExitCode::SUCCESS
        }
        Command::Sil(args) => finish(sil::main(&args)),
        Command::Hil(args) => finish(hil::main(&args)),
        Command::Experiment(args) => finish_table(experiment_cmd::main(&args)),
        Command::Plot(args) => match plot_cmd::main(&args) {
            Ok(said) => out_line(&said),
            Err(e) => finish(Err(e)),
        },
        Command::Sweep(args) => finish_table(sweep_cmd::main(&args)),
        Command::Planner {
            port,
            baud,
            f32,
            key,
        } => {
            // A port: `--key FILE` or `--insecure`, never a key made up here.
            let key = match key.key(true) {
                Ok(k) => k,
                Err(e) => return finish(Err(e)),
            };
            match planner_cmd::main(&port, baud, f32, &key) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("planner: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Key { action } => match key_cmd::main(&action) {
            Ok(said) => out_line(&said),
            Err(e) => {
                eprintln!("error: key: {e}");
                ExitCode::from(2)
            }
        },
        Command::Scenarios {
            action: Some(ScenariosAction::Show { name, experiment }),
        } => match builtin_text(&name, experiment) {
            Some(text) => out_line(text.trim_end()),
            None => {
                eprintln!(
                    "error: scenarios show: {name:?} is not a built-in {} (vigil scenarios \
                     lists them)",
                    if experiment { "experiment" } else { "scenario" }
                );
                ExitCode::from(2)
            }
        },
        Command::Scenarios { action: None } => {
            let mut text = String::new();
            for (name, _) in hil_sim::scenario::BUILTIN {
                match hil_sim::scenario::Scenario::builtin(name) {
                    Some(Ok(s)) => text += &format!("{name:<12} {}\n", s.description),
                    Some(Err(e)) => text += &format!("{name:<12} (invalid: {e})\n"),
                    None => {}
                }
            }
            text += "\nexperiments (vigil experiment NAME):\n";
            for (name, _) in hil_sim::study::experiment::BUILTIN_EXPERIMENTS {
                match hil_sim::study::experiment::Experiment::builtin(name) {
                    Some(Ok(e)) => text += &format!("{name:<12} {}\n", e.title),
                    Some(Err(e)) => text += &format!("{name:<12} (invalid: {e})\n"),
                    None => {}
                }
            }
            out_line(text.trim_end())
        }
    }
}
