//! `host`: the vigil command line.
//!
//! - `host solve PROBLEM.json` solves one tick's problem offline and prints JSON.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod solve;

#[derive(Parser)]
#[command(
    name = "host",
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
        /// The problem file (format: README.md, "host solve").
        problem: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Solve { problem } => match solve::run(&problem) {
            Ok(out) => {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&out).expect("output serialises")
                );
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {}: {e}", problem.display());
                ExitCode::from(2)
            }
        },
    }
}
