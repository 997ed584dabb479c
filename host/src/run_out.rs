//! A run's folder, written as the run goes (`vigil sil`, `vigil hil`): the outputs of
//! [`hil_sim::report::stream::RunWriter`], and what reproduces the run, `run.json` (the
//! command line, the version, the git commit, the seed, the ticks) and `scenario.toml` (the
//! scenario's text as loaded, from its file or the built-in one; `--seed` and `--ticks` are in
//! `run.json`).
//!
//! Ctrl-C (SIGINT) stops a run at the next tick boundary: the summary and figures of the ticks
//! that ran are written, and the program exits with [`EXIT_INTERRUPTED`] (130, as a shell
//! reports a process ended by SIGINT). A second Ctrl-C exits at once, with the same code.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Once;

use hil_sim::link::Link;
use hil_sim::report::output::Summary;
use hil_sim::report::stream::{RunWriter, WriterOptions};
use hil_sim::scenario::Scenario;
use hil_sim::session::{run_observed, Event, Exchange, Observer, RunOptions, RunStart, TickRecord};
use serde_json::json;

use crate::sil::SilError;

/// The exit code of a run stopped by Ctrl-C.
pub const EXIT_INTERRUPTED: u8 = 130;

/// Set by the first Ctrl-C: the run stops at the next tick boundary.
static STOP: AtomicBool = AtomicBool::new(false);
static HANDLER: Once = Once::new();

/// Installs the Ctrl-C handler (once per process).
fn install_handler() {
    HANDLER.call_once(|| {
        let installed = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                std::process::exit(i32::from(EXIT_INTERRUPTED));
            }
            eprintln!(
                "\ninterrupted: stopping after this tick and writing the outputs \
                 (Ctrl-C again to quit at once)"
            );
        });
        if let Err(e) = installed {
            eprintln!("warning: no Ctrl-C handler ({e}); Ctrl-C will end the run unwritten");
        }
    });
}

/// Where and how a run writes its folder.
#[derive(Debug, Clone)]
pub struct RunOut {
    /// The folder.
    pub dir: PathBuf,
    /// Draw the figures (`--no-plots`: not).
    pub plots: bool,
    /// Write `run.mcap` (`--no-mcap`: not).
    pub mcap: bool,
    /// Serve its channels live on this address (`--live`).
    pub live: Option<String>,
    /// `--scenario` as given (a file or a built-in name).
    pub scenario_arg: String,
    /// The scenario's TOML text as loaded; `None` if it cannot be read again.
    pub scenario_text: Option<String>,
}

/// The scenario's text: the file's, or the built-in one's.
pub fn scenario_text(arg: &str) -> Option<String> {
    let path = Path::new(arg);
    if path.is_file() {
        return std::fs::read_to_string(path).ok();
    }
    Scenario::builtin_text(arg).map(str::to_string)
}

/// `run.json`: what reproduces the run, and how it ended.
fn run_json(s: &Scenario, opts: &RunOptions, out: &RunOut, link: &str) -> serde_json::Value {
    let args: Vec<String> = std::env::args().collect();
    let source = if Path::new(&out.scenario_arg).is_file() {
        format!("file {}", out.scenario_arg)
    } else {
        format!("built-in {}", out.scenario_arg)
    };
    json!({
        "command_line": args,
        "version": env!("CARGO_PKG_VERSION"),
        "git_commit": env!("VIGIL_GIT_COMMIT"),
        "scenario": s.name,
        "scenario_source": source,
        "scenario_file": out.scenario_text.as_ref().map(|_| "scenario.toml"),
        "seed": opts.seed,
        "ticks_planned": opts.ticks,
        "planner": opts.planner.to_string(),
        "link": link,
        "started_unix_s": std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
    })
}

fn write_json(dir: &Path, v: &serde_json::Value) -> Result<(), String> {
    let text = serde_json::to_string_pretty(v).map_err(|e| e.to_string())? + "\n";
    std::fs::write(dir.join("run.json"), text).map_err(|e| format!("run.json: {e}"))
}

/// The run's writer, and `run.json` and `scenario.toml` once the folder exists.
struct Writing<'a> {
    writer: RunWriter<'a>,
    out: &'a RunOut,
    run_json: serde_json::Value,
}

impl Observer for Writing<'_> {
    fn start(&mut self, start: &RunStart<'_>) -> Result<(), String> {
        // Once per run, before its first tick (--allow-missing-features).
        for m in start.planned_without {
            eprintln!(
                "warning: the planner's build lacks the feature `{}`: the config's `{} = \"{}\"` \
                 is sent as `{} = \"{}\"`, what the robots are planned with \
                 (summary.json: planned_without)",
                m.feature, m.field, m.asked, m.field, m.planned
            );
        }
        self.writer.start(start)?;
        write_json(&self.out.dir, &self.run_json)?;
        if let Some(text) = &self.out.scenario_text {
            std::fs::write(self.out.dir.join("scenario.toml"), text)
                .map_err(|e| format!("scenario.toml: {e}"))?;
        }
        Ok(())
    }

    fn tick(&mut self, t: &TickRecord, x: &Exchange, events: &[Event]) -> Result<(), String> {
        self.writer.tick(t, x, events)
    }
}

/// Runs `s` over `link`, writing the folder as it goes; `progress` after each tick. Returns the
/// summary (its `interrupted` set after Ctrl-C). A run that fails after it started still
/// writes its summary and figures, then returns the error.
pub fn run_and_write(
    s: &Scenario,
    opts: &RunOptions,
    link: &mut dyn Link,
    out: &RunOut,
    progress: &mut dyn FnMut(u32),
) -> Result<Summary, SilError> {
    install_handler();
    let link_name = link.kind().to_string();
    let info = run_json(s, opts, out, &link_name);
    let metadata: BTreeMap<String, String> = [
        ("version", env!("CARGO_PKG_VERSION").to_string()),
        ("git_commit", env!("VIGIL_GIT_COMMIT").to_string()),
        ("scenario", s.name.clone()),
        ("seed", opts.seed.to_string()),
        (
            "command_line",
            std::env::args().collect::<Vec<_>>().join(" "),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    let live = match &out.live {
        Some(addr) => {
            let server = hil_sim::report::live::LiveServer::start(addr)
                .map_err(|e| SilError::Scenario(format!("--live {addr}: {e}")))?;
            eprintln!(
                "live: ws://{} (Foxglove: Open connection, Foxglove WebSocket)",
                server.addr()
            );
            Some(std::sync::Arc::new(server))
        }
        None => None,
    };
    let mut writing = Writing {
        writer: RunWriter::new(
            &out.dir,
            s,
            WriterOptions {
                plots: out.plots,
                mcap: out.mcap,
                metadata,
                live: live.clone(),
            },
        ),
        out,
        run_json: info,
    };
    let (mut log, failed) = run_observed(s, link, opts, progress, &mut writing, Some(&STOP))
        .map_err(|e| SilError::Run(e.to_string()))?;
    // A Ctrl-C also reaches a planner or QEMU in the same process group: the tick it broke
    // counts as interrupted, not failed.
    let interrupted = log.interrupted || STOP.load(Ordering::SeqCst);
    log.interrupted = interrupted;
    let error = failed.as_ref().map(ToString::to_string);
    let summary = writing
        .writer
        .finish(&log)
        .map_err(|e| SilError::Run(format!("{}: {e}", out.dir.display())))?;
    if let Some(l) = &live {
        if l.dropped() > 0 {
            eprintln!(
                "live: {} messages not sent (a client's queue was full)",
                l.dropped()
            );
        }
    }
    let mut end = writing.run_json;
    end["ticks_run"] = json!(log.ticks_run);
    end["interrupted"] = json!(interrupted);
    end["error"] = json!(error);
    write_json(&out.dir, &end).map_err(SilError::Run)?;
    match failed {
        Some(e) if !interrupted => Err(SilError::Run(format!(
            "{e} (the outputs of the {} ticks that ran are in {})",
            log.ticks_run,
            out.dir.display()
        ))),
        _ => Ok(summary),
    }
}
