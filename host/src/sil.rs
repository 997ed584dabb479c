//! `vigil sil`: software in the loop. The world runs here; the planner runs in its own process
//! on a pseudo-terminal (`--link pty`, the default), in this process behind an in-memory byte
//! pipe (`--link inproc`), or on a board (`--port DEV`). Formats: README.md, "vigil sil".

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use clap::{Args, ValueEnum};
use hil_sim::link::fault::FaultConfig;
use hil_sim::link::inproc::InProcLink;
use hil_sim::link::serial::PtyLink;
use hil_sim::link::Link;
use hil_sim::report::motion::{MotionSummary, SpeedBound};
use hil_sim::report::output::Summary;
use hil_sim::risk::baseline::PlannerKind;
use hil_sim::scenario::{Scenario, BUILTIN, DEFAULT_SCENARIO};
use hil_sim::session::RunOptions;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::run_out::{run_and_write, RunOut};

/// Which link to the planner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LinkArg {
    // Plain comments, not doc comments: documented values would switch `--help` to clap's long
    // layout, unlike `vigil hil --help`; the `--link` flag's help lists them instead.
    // The planner in its own process (`vigil planner`) on a pseudo-terminal pair.
    Pty,
    // The planner in this process; every frame still goes through the protocol.
    Inproc,
}

/// The scenario options of `vigil sil` and `vigil hil`.
#[derive(Args, Debug)]
pub struct ScenarioArgs {
    /// A scenario file (TOML) or a built-in scenario's name (`vigil scenarios`).
    #[arg(long, default_value = DEFAULT_SCENARIO)]
    pub scenario: String,
    /// Output folder; default `runs/<scenario>-<seed>/`, or `….2`, `….3`, … when that holds an
    /// earlier run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an `--out` folder that already holds files.
    #[arg(long)]
    pub force: bool,
    /// Seed (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Ticks to run (default: the scenario's), at least 1.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub ticks: Option<u32>,
    /// Faults to inject on the link per frame, both ways, seeded by the run's seed:
    /// `drop=P,corrupt=P,dup=P,delay=MS,delay_p=P,outage=A..B` (any subset).
    #[arg(long, value_name = "SPEC")]
    pub faults: Option<FaultConfig>,
    /// Ticks in a row without an answer that end the run; 0: never (default 3, 0 with
    /// `--faults`).
    #[arg(long, value_name = "N")]
    pub max_missed: Option<u32>,
    /// The planner: `risk-aware` (the paper's chance constraints), or a baseline:
    /// `risk-neutral` (no zone constraints) or `worst-case` (a clearance of the zone's disc
    /// plus 3·σ_max).
    #[arg(long, value_name = "KIND", default_value_t = PlannerKind::RiskAware)]
    pub planner: PlannerKind,
    /// Skip the figures: `trajectories` and `trace` (PNG and SVG) and `belief.png` (every other
    /// output is written).
    #[arg(long)]
    pub no_plots: bool,
    /// Skip `run.mcap` (about 1.8 KB per fig3 tick; every other output is written).
    #[arg(long, conflicts_with = "live")]
    pub no_mcap: bool,
    /// Serve run.mcap's channels live over Foxglove's WebSocket protocol while the run goes
    /// on, on ADDR (default 127.0.0.1:8765; port 0: any free port). In Foxglove: Open
    /// connection, Foxglove WebSocket, ws://ADDR.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = hil_sim::report::live::DEFAULT_ADDR)]
    pub live: Option<String>,
    /// Pace the ticks at the scenario's dt on a drift-free schedule, as robots send their
    /// state; an answer not in before the next tick is a deadline miss (counted, the robots
    /// apply their failsafe that tick). The default with `--port`.
    #[arg(long, overrides_with = "no_realtime")]
    pub realtime: bool,
    /// Do not pace the ticks, even with `--port`: each tick goes as soon as the last answer is in.
    #[arg(long, overrides_with = "realtime")]
    pub no_realtime: bool,
    /// Run even when the scenario asks for a planner feature the planner's build lacks (its
    /// HelloAck: `belief = "posterior"` without the zone belief, `jammed = "rescue"` or
    /// `parked = "pull"` without the rescue): the Config is sent as the planner will plan it
    /// (`belief = "prior"`, …), with a warning, and summary.json's `planned_without` lists the
    /// fields. Without it such a run is refused.
    #[arg(long)]
    pub allow_missing_features: bool,
}

impl ScenarioArgs {
    /// The scenario, its run options (seed, ticks, the given timeout) and the output folder.
    pub fn load(&self, timeout: Duration) -> Result<(Scenario, RunOptions, RunOut), SilError> {
        let s = load_scenario(&self.scenario).map_err(SilError::Scenario)?;
        let mut opts = RunOptions::for_scenario(&s);
        if let Some(seed) = self.seed {
            opts.seed = seed;
        }
        if let Some(ticks) = self.ticks {
            opts.ticks = ticks;
        }
        opts.timeout = timeout;
        opts.planner = self.planner;
        opts.realtime = self.realtime;
        opts.allow_missing_features = self.allow_missing_features;
        opts.max_consecutive_timeouts =
            self.max_missed
                .unwrap_or(if self.faults.is_some() { 0 } else { 3 });
        let out = crate::out_dir::resolve(
            self.out.as_deref(),
            PathBuf::from(format!("runs/{}-{}", s.name, opts.seed)),
            self.force,
        )?;
        let out = RunOut {
            dir: out,
            plots: !self.no_plots,
            mcap: !self.no_mcap,
            live: self.live.clone(),
            scenario_arg: self.scenario.clone(),
            scenario_text: crate::run_out::scenario_text(&self.scenario),
        };
        Ok((s, opts, out))
    }
}

/// `vigil sil` arguments.
#[derive(Args, Debug)]
pub struct SilArgs {
    /// Scenario, output folder, seed, ticks.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Link to the planner: `pty`, in its own process (`vigil planner`) on a pseudo-terminal
    /// pair; `inproc`, in this process, every frame still through the protocol.
    #[arg(long, value_enum, default_value_t = LinkArg::Pty, conflicts_with = "port")]
    pub link: LinkArg,
    /// Talk to a planner already running on this serial device (a board) instead.
    #[arg(long)]
    pub port: Option<String>,
    /// Baud rate for `--port`.
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// How long to wait for each answer (ms). Default 1000; with `--faults` on a link whose
    /// both ends are this program's (`inproc`, `pty`), 200 + 2 × the fault delay, since every
    /// lost frame waits the whole timeout and the planner answers in milliseconds.
    #[arg(long)]
    pub timeout_ms: Option<u64>,
    /// Run the planner in f32, as on the MCU (the solver tolerance defaults to f32's, 1e-6).
    #[arg(long)]
    pub f32: bool,
    /// How often a planner process that died is restarted (`--link pty`); 0: a dead planner
    /// ends the run.
    #[arg(long, value_name = "N", default_value_t = 3)]
    pub planner_restarts: u32,
    /// The team key.
    #[command(flatten)]
    pub key: crate::key_cmd::KeyArgs,
}

/// Why `vigil sil` failed: a refused scenario (exit 2, nothing ran) or a failed run (exit 1).
#[derive(Debug)]
pub enum SilError {
    /// The scenario was refused.
    Scenario(String),
    /// The run failed.
    Run(String),
}

/// Loads a scenario by file name or built-in name; errors name the file, the field, the reason.
///
/// A valid scenario with a suspicious start ([`Scenario::warnings`]) runs, after a warning per
/// finding on stderr.
pub fn load_scenario(arg: &str) -> Result<Scenario, String> {
    let s = load_named(
        arg,
        "scenario",
        Scenario::from_toml,
        Scenario::builtin,
        BUILTIN,
    )?;
    for w in s.warnings() {
        eprintln!("warning: {arg}: {w}");
    }
    Ok(s)
}

/// Loads `arg` as a file if one exists, else as a built-in by name (`what`: "scenario",
/// "experiment"); an unknown name lists the built-in ones.
pub fn load_named<T, E: std::fmt::Display>(
    arg: &str,
    what: &str,
    parse: impl Fn(&str) -> Result<T, E>,
    builtin: impl Fn(&str) -> Option<Result<T, E>>,
    builtins: &[(&str, &str)],
) -> Result<T, String> {
    let path = Path::new(arg);
    if path.is_file() {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{arg}: {e}"))?;
        return parse(&text).map_err(|e| format!("{arg}: {e}"));
    }
    match builtin(arg) {
        Some(s) => s.map_err(|e| format!("built-in {what} {arg}: {e}")),
        None => {
            let names: Vec<&str> = builtins.iter().map(|(n, _)| *n).collect();
            Err(format!(
                "{arg}: no such file, and not a built-in {what} ({})",
                names.join(", ")
            ))
        }
    }
}

/// The answer timeout (ms): `--timeout-ms`, else 1000, or with `--faults` on a local link
/// 200 + 2 × the fault delay (a lost frame costs the whole timeout; `--faults drop=0.1` took 61 s
/// at 1000 ms for a 300-tick run).
fn timeout_ms(args: &SilArgs) -> u64 {
    match (args.timeout_ms, &args.scenario.faults, &args.port) {
        (Some(ms), _, _) => ms,
        (None, Some(f), None) if f.is_active() => {
            200 + 2 * u64::try_from(f.delay.as_millis()).unwrap_or(u64::MAX / 4)
        }
        _ => 1000,
    }
}

/// Whether the ticks are paced at dt: `--realtime`, or by default with `--port` (a board
/// answers in wall time, so its deadline is tested) unless `--no-realtime`.
fn realtime(args: &SilArgs) -> bool {
    args.scenario.realtime || (args.port.is_some() && !args.scenario.no_realtime)
}

/// Runs `vigil sil`; returns the summary and the output folder.
pub fn main(args: &SilArgs) -> Result<(Summary, PathBuf), SilError> {
    let key = args.key.key(args.port.is_some())?;
    let (s, mut opts, out) = args
        .scenario
        .load(Duration::from_millis(timeout_ms(args)))?;
    opts.max_planner_restarts = args.planner_restarts;
    opts.realtime = realtime(args);

    let faults = args.scenario.faults.clone().unwrap_or_default();
    let seed = opts.seed;
    let link: Box<dyn Link> = match (&args.port, args.link) {
        (Some(dev), _) => Box::new(
            PtyLink::open(dev, args.baud, &key)
                .map_err(run_err)?
                .with_faults(faults, seed),
        ),
        (None, LinkArg::Inproc) if args.f32 => {
            Box::new(InProcLink::<f32>::with_key(&key, faults, seed).forget_replies())
        }
        (None, LinkArg::Inproc) => {
            Box::new(InProcLink::<f64>::with_key(&key, faults, seed).forget_replies())
        }
        (None, LinkArg::Pty) => {
            let exe = std::env::current_exe().map_err(run_err)?;
            let mut planner_args = vec!["planner".to_string()];
            if args.f32 {
                planner_args.push("--f32".into());
            }
            Box::new(
                PtyLink::spawn(&exe, &planner_args, &key)
                    .map_err(run_err)?
                    .with_faults(faults, seed),
            )
        }
    };
    execute(&s, &opts, link, out)
}

/// Runs `s` over `link` with a progress bar, writing every output into `out` as the run goes
/// ([`crate::run_out`]), then drops the link (a child planner or QEMU ends); the one run loop
/// of `vigil sil` and `vigil hil`.
pub fn execute(
    s: &Scenario,
    opts: &RunOptions,
    mut link: Box<dyn Link>,
    out: RunOut,
) -> Result<(Summary, PathBuf), SilError> {
    let bar =
        ProgressBar::with_draw_target(Some(u64::from(opts.ticks)), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} ticks {per_sec} {eta}")
            .map(|s| s.progress_chars("=> "))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(format!("{} seed {}", s.name, opts.seed));
    let result = run_and_write(s, opts, link.as_mut(), &out, &mut |done| {
        bar.set_position(u64::from(done))
    });
    bar.finish_and_clear();
    drop(link);
    Ok((result?, out.dir))
}

/// A failure to set a link up, as a failed run.
pub fn run_err(e: impl std::fmt::Display) -> SilError {
    SilError::Run(e.to_string())
}

/// The motion lines of the end-of-run table (summary.json `motion`).
fn motion_lines(t: &mut String, m: &MotionSummary) {
    let f = |v: f64, digits: usize| {
        if v.is_finite() {
            format!("{v:.digits$}")
        } else {
            "-".into()
        }
    };
    let pct = |v: f64| {
        if v.is_finite() {
            format!("{:.1} %", 100.0 * v)
        } else {
            "-".into()
        }
    };
    let speed = match m.limits.speed {
        SpeedBound::Box(u) => format!("|ux|, |uy| ≤ {u} m/s"),
        SpeedBound::Norm(v) => format!("‖u‖ ≤ {v} m/s"),
    };
    let accel = m.limits.accel.map_or_else(
        || "no accel bound".into(),
        |a| format!("‖Δu‖/dt ≤ {a} m/s²"),
    );
    let standoff = m
        .limits
        .standoff
        .map_or_else(|| "no standoff".into(), |d| format!("standoff {d} m"));
    let _ = writeln!(t, "motion (limits: {speed}, {accel}, {standoff}):");
    let _ = writeln!(
        t,
        "  turns > 90°: {} of {} moving pairs (mean turn {}°) · at rest {} · at the speed limit {}{}",
        pct(m.turns_over_90_share),
        m.moving_pairs,
        f(m.mean_turn_deg, 0),
        pct(m.share_at_rest),
        pct(m.share_at_speed_limit),
        m.share_at_accel_limit
            .map_or_else(String::new, |v| format!(" · at the accel limit {}", pct(v)))
    );
    let _ = writeln!(
        t,
        "  accel (m/s²): p99 {} peak {} · planner's commands p99 {} peak {}{}",
        f(m.accel_p99_mps2, 2),
        f(m.accel_peak_mps2, 2),
        f(m.accel_planned_p99_mps2, 2),
        f(m.accel_planned_peak_mps2, 2),
        m.accel_within_limit_share
            .map_or_else(String::new, |v| format!(", within a_max {}", pct(v)))
    );
    let per_robot: Vec<String> = m.path_length_m.iter().map(|l| f(*l, 1)).collect();
    let _ = writeln!(
        t,
        "  path length (m): mean {} ({}) · least distance to a target {} m{}",
        f(m.path_length_mean_m, 1),
        per_robot.join(", "),
        f(m.min_target_distance_m, 3),
        match (m.share_beyond_standoff, m.share_below_half_standoff) {
            (Some(b), Some(h)) =>
                format!(" · beyond the standoff {} · below half {}", pct(b), pct(h)),
            _ => String::new(),
        }
    );
}

/// The summary table printed at the end of a run.
pub fn table(s: &Summary, out: &Path) -> String {
    let mut t = String::new();
    let f = |v: f64| {
        if v.is_finite() {
            format!("{v:.4}")
        } else {
            "-".into()
        }
    };
    let _ = writeln!(
        t,
        "{} · seed {} · {} ticks · {} link · {:.3} s wall ({:.0} ticks/s, {:.0}× real time)",
        s.scenario, s.seed, s.ticks, s.link, s.wall_s, s.ticks_per_s, s.speed_vs_real_time
    );
    let _ = writeln!(
        t,
        "trace (m²): mean {} max {} · first 10 ticks {} · last half {}",
        f(s.mean_trace),
        f(s.max_trace),
        f(s.mean_trace_first_10),
        f(s.mean_trace_last_half)
    );
    let _ = writeln!(
        t,
        "tracking (from tick {}): RMSE {} m · MSE / trace {} · beyond the 99 % bound {}",
        s.tracking.from_tick,
        f(s.tracking.rmse_m),
        f(s.tracking.mse_over_trace),
        f(s.tracking.share_beyond_99)
    );
    motion_lines(&mut t, &s.motion);
    let _ = writeln!(
        t,
        "per robot: least clearance over the run (m; negative: it was inside), and ticks"
    );
    let _ = writeln!(
        t,
        "{:<6} {:>14} {:>14} {:>14} {:>14} {:>9} {:>7} {:>9}",
        "",
        "sensing disc",
        "sensing μ",
        "jamming disc",
        "jammer μ",
        "attacked",
        "jammed",
        "stopped"
    );
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    for r in &s.robots {
        let _ = writeln!(
            t,
            "{:<6} {:>14} {:>14} {:>14} {:>14} {:>9} {:>7} {:>9}",
            format!("robot {}", r.robot),
            f(min(&r.min_clearance_sensing_disc_m)),
            f(min(&r.min_clearance_sensing_mean_m)),
            f(min(&r.min_clearance_comm_disc_m)),
            f(min(&r.min_clearance_comm_mean_m)),
            r.ticks_attacked,
            r.ticks_jammed,
            r.ticks_failsafe
        );
    }
    let _ = writeln!(
        t,
        "  (disc: the zone's true disc, the jammer's radius δ₂·c* at each tick; μ: distance to the \
         zone's mean as the planner knows it, \"-\" without such a zone; stopped: ticks the \
         failsafe stopped the robot)"
    );
    let rr = &s.run_risk;
    let _ = writeln!(
        t,
        "run-level risk: robot-ticks attacked {:.2} %, jammed {:.2} % · ticks with a robot jammed \
         {:.2} % · P(jammed again next tick) {} · longest jammed spell {} ticks ({} over {}) · \
         stuck events {}",
        100.0 * rr.attacked_share,
        100.0 * rr.jammed_share,
        100.0 * rr.ticks_any_jammed_share,
        rr.jammed_again.map_or("-".into(), |p| format!("{p:.3}")),
        rr.longest_jammed_spell,
        rr.long_jammed_spells,
        hil_sim::report::run_risk::LONG_SPELL,
        rr.stuck_events
    );
    let status: Vec<String> = s
        .solver
        .status
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    // The planner's tick cost is what its clock counts: µs on the host, SysTick counts under
    // QEMU (40 emulated instructions each), CPU cycles on a board.
    let cost_unit = match s.link.as_str() {
        "qemu" => "SysTick counts",
        "serial" => "cycles",
        _ => "µs",
    };
    let _ = writeln!(
        t,
        "solver: {} ticks · iterations p50 {} p99 {} · planner's tick p50 {} p99 {} {cost_unit} · \
         round trip p50 {} p99 {} µs",
        status.join(", "),
        s.solver.iterations_p50,
        s.solver.iterations_p99,
        s.tick_cost.p50,
        s.tick_cost.p99,
        s.round_trip_us.p50,
        s.round_trip_us.p99
    );
    if let (Some(p50), Some(max)) = (s.instructions_p50, s.instructions_max) {
        let _ = writeln!(
            t,
            "emulated instructions per tick: p50 {p50} max {max} (QEMU, SysTick counts × 40)"
        );
    }
    let l = &s.link_counters;
    // Every frame but a ConfigBegin and the Config chunks before the last is answered, so on a
    // clean link the frames received are the frames sent less those.
    let _ =
        writeln!(
        t,
        "link frames: {} sent, {} received valid · rejected by the host's decoder: {} (of which \
         CRC {}) · ticks without an answer {} · answers to an older tick, dropped {}",
        l.frames_sent, l.frames_received, l.decode_errors, l.crc_errors, l.timeouts, l.stale_replies
    );
    if s.faults.dropped + s.faults.corrupted + s.faults.duplicated + s.faults.delayed > 0 {
        let _ = writeln!(
            t,
            "faults injected: dropped {} corrupted {} duplicated {} delayed {}",
            s.faults.dropped, s.faults.corrupted, s.faults.duplicated, s.faults.delayed
        );
    }
    if let Some(p) = &s.pacing {
        let _ = writeln!(
            t,
            "paced at {} ms: deadline misses {} of {} ticks · start late p50 {} p99 {} max {} µs · period p1 {} p99 {} max {} µs",
            p.period_us as f64 / 1000.0,
            p.deadline_misses,
            p.ticks,
            opt(p.start_lateness_us.p50),
            opt(p.start_lateness_us.p99),
            p.start_lateness_us.max,
            opt(p.period_jitter_us.period_p1),
            opt(p.period_jitter_us.period_p99),
            p.period_jitter_us.period_max,
        );
    }
    if s.planner_restarts > 0 {
        let _ = writeln!(t, "planner restarts: {}", s.planner_restarts);
    }
    if s.interrupted {
        let _ = writeln!(
            t,
            "interrupted (Ctrl-C) after {} ticks: the figures are those of the ticks that ran",
            s.ticks
        );
    }
    let _ = write!(t, "outputs: {}", out.display());
    t
}

/// A figure or "-" when there is none.
fn opt(v: Option<u64>) -> String {
    v.map_or_else(|| "-".into(), |v| v.to_string())
}

#[cfg(test)]
mod tests {
    use hil_sim::report::motion::MotionLimits;

    use super::*;

    #[test]
    fn the_motion_lines_name_the_limits_and_show_their_figures_only_when_set() {
        let paper = MotionLimits {
            speed: SpeedBound::Box(1.0),
            accel: None,
            standoff: None,
        };
        let m = MotionSummary::of_ticks(&[], 0.1, &paper);
        let mut t = String::new();
        motion_lines(&mut t, &m);
        assert!(t.starts_with("motion (limits: |ux|, |uy| ≤ 1 m/s, no accel bound, no standoff):"));
        assert!(
            !t.contains("within a_max") && !t.contains("standoff 0"),
            "{t}"
        );
        let flyable = MotionLimits {
            speed: SpeedBound::Norm(1.0),
            accel: Some(2.0),
            standoff: Some(0.5),
        };
        let mut t = String::new();
        motion_lines(&mut t, &MotionSummary::of_ticks(&[], 0.1, &flyable));
        for part in [
            "‖u‖ ≤ 1 m/s, ‖Δu‖/dt ≤ 2 m/s², standoff 0.5 m",
            "at the accel limit -",
            "within a_max -",
            "beyond the standoff - · below half -",
        ] {
            assert!(t.contains(part), "{part} missing from:\n{t}");
        }
    }
}

#[cfg(test)]
mod timeout_tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        sil: SilArgs,
    }

    fn timeout(args: &[&str]) -> u64 {
        timeout_ms(&Cli::try_parse_from([&["sil"], args].concat()).unwrap().sil)
    }

    fn paced(args: &[&str]) -> bool {
        realtime(&Cli::try_parse_from([&["sil"], args].concat()).unwrap().sil)
    }

    #[test]
    fn a_board_is_paced_by_default_and_local_links_on_request() {
        assert!(!paced(&[]));
        assert!(!paced(&["--link", "inproc"]));
        assert!(paced(&["--realtime"]));
        assert!(paced(&["--port", "/dev/ttyUSB0"]));
        assert!(!paced(&["--port", "/dev/ttyUSB0", "--no-realtime"]));
        // The last of the two flags wins.
        assert!(paced(&["--no-realtime", "--realtime"]));
        assert!(!paced(&["--realtime", "--no-realtime"]));
    }

    /// A lost frame waits the whole timeout: with faults on a local link the default is short,
    /// and it covers the injected delay; a board (`--port`) and an explicit value are kept.
    #[test]
    fn faults_on_a_local_link_shorten_the_default_timeout() {
        assert_eq!(timeout(&[]), 1000);
        assert_eq!(timeout(&["--faults", "drop=0.1"]), 200);
        assert_eq!(timeout(&["--faults", "delay=50,delay_p=0.2"]), 300);
        assert_eq!(
            timeout(&["--faults", "drop=0.1", "--timeout-ms", "700"]),
            700
        );
        assert_eq!(
            timeout(&["--faults", "drop=0.1", "--port", "/dev/ttyUSB0"]),
            1000
        );
    }
}
