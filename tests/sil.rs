//! SIL end to end: `vigil sil` runs the world and spawns `vigil planner` in its own process on a
//! real pseudo-terminal pair. The planner-kill tests run the same loop in this process
//! (`hil_sim::session::run`, the planner still `vigil planner` on a pty) and kill the planner
//! at a chosen tick from the loop's progress callback.
#![allow(
    clippy::cast_possible_truncation,
    reason = "tick counts of a test run, far below usize::MAX"
)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::thread::sleep;
use std::time::{Duration, Instant};

use hil_sim::link::serial::PtyLink;
use hil_sim::mission::FailsafeKind;
use hil_sim::scenario::{Scenario, DEFAULT_SCENARIO};
use hil_sim::session::{run, Answer, Event, EventKind, RunError, RunLog, RunOptions};
use protocol::Status;

/// The `vigil` binary, beside this test's executable (target/<profile>/deps/sil-… → ../vigil).
fn host() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps");
    let host = dir.join("vigil");
    assert!(
        host.is_file(),
        "{} is missing: build it first (cargo test --workspace does, or cargo build -p host)",
        host.display()
    );
    host
}

fn sil(args: &[&str]) -> Output {
    Command::new(host())
        .arg("sil")
        .args(args)
        .output()
        .expect("run vigil sil")
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "vigil sil failed: {}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

#[test]
fn default_scenario_over_a_real_pty_tracks_and_writes_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let ticks = 120;
    let o = sil(&["--ticks", "120", "--out", out.to_str().unwrap()]);
    ok(&o);

    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["link"], "pty");
    assert_eq!(summary["scenario"], "fig3");
    assert_eq!(summary["ticks"], ticks);
    // Every tick got its command: a TickOutput each, no timeout, no refusal.
    let status = summary["solver"]["status"].as_object().unwrap();
    let planned: u64 = Answer::PLANNED
        .iter()
        .filter_map(|a| status.get(a.as_str()).and_then(|v| v.as_u64()))
        .sum();
    assert_eq!(planned, ticks, "status counts {status:?}");
    let link = &summary["link_counters"];
    assert_eq!(link["timeouts"], 0);
    assert_eq!(link["crc_errors"], 0, "a clean link has no CRC errors");
    assert_eq!(link["decode_errors"], 0);
    // The default run is authenticated: a fresh key for the run, handed to `vigil planner`.
    assert_eq!(link["link_auth"], "hmac-sha256-64");
    assert_eq!(link["auth_failed"], 0);
    assert_eq!(link["replayed"], 0);
    // Hello, ConfigBegin, the chunks and one TickInput per tick; one answer each (chunks but
    // the last are not answered).
    let sent = link["frames_sent"].as_u64().unwrap();
    let received = link["frames_received"].as_u64().unwrap();
    assert!(sent >= ticks + 3, "{sent}");
    assert_eq!(
        received,
        ticks + 2,
        "HelloAck, ConfigAck, one TickOutput per tick"
    );
    // Tracking works: the uncertainty falls.
    let first = summary["mean_trace_first_10"].as_f64().unwrap();
    let last = summary["mean_trace_last_half"].as_f64().unwrap();
    assert!(last < first, "last half {last} vs first ten ticks {first}");
    assert!(summary["tick_cost"]["p50"].as_f64().unwrap() > 0.0);

    let (h, rows) = read_csv(&out.join("ticks.csv"));
    assert_eq!(
        h,
        [
            "tick",
            "t",
            "robot",
            "x",
            "y",
            "ux",
            "uy",
            "sensor_ok",
            "link_ok",
            "status",
            "instructions",
            // fig3's exact risk (hil-sim's output): no sensing zone, one communication zone.
            "p_jam_0"
        ]
    );
    assert_eq!(rows.len(), 4 * ticks as usize);
    for r in &rows {
        for v in &r[3..7] {
            assert!(v.parse::<f64>().unwrap().is_finite());
        }
        assert_ne!(r[9], "no_reply");
        // Instruction counts exist only on the qemu link.
        assert_eq!(r[10], "");
    }
    let (h, rows) = read_csv(&out.join("targets.csv"));
    assert_eq!(
        h,
        ["tick", "target", "x_true", "y_true", "x_est", "y_est", "trace"]
    );
    assert_eq!(rows.len(), 2 * ticks as usize);
    for r in &rows {
        for v in &r[2..7] {
            assert!(v.parse::<f64>().unwrap().is_finite(), "{r:?}");
        }
    }
    let (h, _) = read_csv(&out.join("events.csv"));
    assert_eq!(h, ["tick", "robot", "event", "detail"]);
    for png in ["trajectories.png", "trace.png"] {
        let bytes = fs::read(out.join(png)).unwrap();
        assert!(bytes.len() > 10_000, "{png}: {} bytes", bytes.len());
        assert_eq!(bytes[..8], PNG_SIGNATURE, "{png}");
    }
    // The summary table names the outputs.
    assert!(String::from_utf8_lossy(&o.stdout).contains(out.to_str().unwrap()));
}

#[test]
fn inproc_and_pty_links_give_identical_ticks() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("pty"), dir.path().join("inproc"));
    let common = ["--ticks", "100", "--seed", "5", "--out"];
    ok(&sil(&[&common[..], &[a.to_str().unwrap()]].concat()));
    ok(&sil(&[
        &common[..],
        &[b.to_str().unwrap(), "--link", "inproc"],
    ]
    .concat()));
    for file in ["ticks.csv", "targets.csv", "events.csv"] {
        let (x, y) = (
            fs::read(a.join(file)).unwrap(),
            fs::read(b.join(file)).unwrap(),
        );
        if file != "events.csv" {
            assert!(x.len() > 1000, "{file}: {} bytes", x.len());
        }
        assert!(x == y, "{file} differs between the pty and the inproc link");
    }
}

/// Starts `vigil planner` on a pseudo-terminal pair as `vigil sil` does, runs fig3 for `ticks`
/// ticks over it, and from the progress callback, once `kill_at` ticks are done, kills the
/// planner process with SIGKILL and waits until it is dead: tick `kill_at` is the first to find
/// the link closed, whatever the machine's speed.
fn run_killing_the_planner_at(
    kill_at: u32,
    ticks: u32,
    max_planner_restarts: u32,
) -> Result<RunLog, RunError> {
    let mut s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
    // Robots that hold without a command: "that tick every robot stood still" below.
    s.mission.limits.failsafe = Some(FailsafeKind::Hold);
    let key = hil_sim::link::keys::random_key().unwrap();
    let mut link = PtyLink::spawn(&host(), &["planner".to_string()], &key).unwrap();
    let planner = link.child_id().expect("a spawned planner");
    let opts = RunOptions {
        ticks,
        timeout: Duration::from_millis(500),
        max_planner_restarts,
        ..RunOptions::for_scenario(&s)
    };
    run(&s, &mut link, &opts, &mut |done| {
        if done == kill_at {
            kill_and_wait(planner);
        }
    })
}

/// SIGKILLs `pid`, a child of this process, and waits until it is a zombie (dead, its files
/// closed, not yet reaped: the link reaps it).
fn kill_and_wait(pid: u32) {
    let killed = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let start = Instant::now();
    loop {
        let stat = fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        // pid (comm) state …; comm may hold spaces, the state follows the last ')'.
        let state = stat.rsplit_once(')').map(|(_, rest)| rest.trim_start());
        if stat.is_empty() || state.is_some_and(|r| r.starts_with('Z')) {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "planner {pid} still alive"
        );
        sleep(Duration::from_millis(1));
    }
}

#[test]
fn killing_the_planner_mid_run_ends_the_run_with_a_clear_error() {
    let e = run_killing_the_planner_at(40, 200, 0).unwrap_err();
    assert!(matches!(e, RunError::Link { tick: 40, .. }), "{e}");
    let e = e.to_string();
    assert!(e.starts_with("tick 40: link to the planner closed"), "{e}");
    assert!(e.contains("the planner process exited (signal: 9"), "{e}");
}

#[test]
fn a_run_that_fails_exits_1_with_the_error_on_stderr() {
    let o = sil(&[
        "--link",
        "inproc",
        "--ticks",
        "50",
        "--faults",
        "outage=5..50",
        "--max-missed",
        "3",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("error: tick 7: no answer from the planner for 3 ticks in a row"),
        "stderr: {stderr}"
    );
}

/// fig3 with `[limits] failsafe = "hold"` written to `dir`: robots that stop without a
/// command (the default retreats: hil-sim/tests/faults.rs checks that).
fn fig3_holding(dir: &Path) -> PathBuf {
    let text = Scenario::builtin_text(DEFAULT_SCENARIO).unwrap();
    let path = dir.join("fig3-hold.toml");
    fs::write(&path, format!("{text}\n[limits]\nfailsafe = \"hold\"\n")).unwrap();
    path
}

fn summary_of(out: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn faults_over_a_real_pty_are_counted_detected_and_survived() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("faulty");
    let o = sil(&[
        "--ticks",
        "80",
        "--timeout-ms",
        "150",
        "--faults",
        "corrupt=0.15,dup=0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let s = summary_of(&out);
    assert_eq!(s["ticks"], 80);
    let f = &s["faults"];
    let (corrupted, duplicated) = (
        f["corrupted"].as_u64().unwrap(),
        f["duplicated"].as_u64().unwrap(),
    );
    assert!(corrupted > 0 && duplicated > 0, "{f}");
    assert_eq!(f["dropped"], 0);
    assert_eq!(f["delayed"], 0);
    assert_eq!(
        corrupted,
        f["to_planner"]["corrupted"].as_u64().unwrap()
            + f["to_host"]["corrupted"].as_u64().unwrap()
    );
    // Every corrupted frame that reached the host was rejected by the host's decoder, and so
    // was every duplicate, as a replay of a counter already seen; nothing else was.
    let link = &s["link_counters"];
    let replayed = link["replayed"].as_u64().unwrap();
    assert_eq!(
        link["decode_errors"].as_u64().unwrap(),
        f["to_host"]["corrupted"].as_u64().unwrap() + replayed,
        "{s}"
    );
    assert!(
        replayed <= f["to_host"]["duplicated"].as_u64().unwrap(),
        "{s}"
    );
    assert_eq!(
        link["auth_failed"], 0,
        "corruption is BadCrc, not a forgery: {s}"
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("faults injected: "));
}

#[test]
fn an_outage_stops_the_robots_and_the_run_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("outage");
    let scenario = fig3_holding(dir.path());
    let o = sil(&[
        "--scenario",
        scenario.to_str().unwrap(),
        "--link",
        "inproc",
        "--ticks",
        "150",
        "--faults",
        "outage=100..120",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let s = summary_of(&out);
    assert_eq!(s["faults"]["dropped"], 20);
    assert_eq!(s["link_counters"]["timeouts"], 20);
    assert_eq!(s["events"]["failsafe_resumed"], 4);
    assert_eq!(s["events"]["no_reply_failsafe"], 80);
    let (h, rows) = read_csv(&out.join("ticks.csv"));
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let (tick, ux, uy, status) = (col("tick"), col("ux"), col("uy"), col("status"));
    for r in &rows {
        let k: u32 = r[tick].parse().unwrap();
        let u: f64 = r[ux].parse::<f64>().unwrap().abs() + r[uy].parse::<f64>().unwrap().abs();
        if (100..120).contains(&k) {
            assert_eq!((r[status].as_str(), u), ("no_reply", 0.0), "tick {k}");
        }
    }
    let moving_after = rows
        .iter()
        .filter(|r| r[tick].parse::<u32>().unwrap() >= 120)
        .any(|r| r[ux] != "0.000" || r[uy] != "0.000");
    assert!(moving_after);
    let (_, events) = read_csv(&out.join("events.csv"));
    assert!(events
        .iter()
        .any(|e| e[0] == "120" && e[2] == "failsafe_resumed" && e[3] == "after 20 ticks stopped"));
}

#[test]
fn a_realtime_run_over_a_real_pty_keeps_every_deadline() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paced");
    let o = sil(&[
        "--realtime",
        "--ticks",
        "40",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let s = summary_of(&out);
    let p = &s["pacing"];
    assert_eq!(p["period_us"], 100_000, "{p}");
    assert_eq!(p["ticks"], 40, "{p}");
    assert_eq!(p["deadline_misses"], 0, "{p}");
    assert_eq!(s["link_counters"]["timeouts"], 0);
    // Paced at dt: the median period is dt, within 1 % (the summary keeps three significant
    // digits, rounded down).
    let p50 = p["period_jitter_us"]["period_p50"].as_u64().unwrap();
    assert!((99_000..=101_000).contains(&p50), "{p}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("deadline misses 0 of 40 ticks"));
    // Unpaced runs say so.
    let fast = dir.path().join("unpaced");
    ok(&sil(&["--ticks", "5", "--out", fast.to_str().unwrap()]));
    assert!(summary_of(&fast)["pacing"].is_null());
}

#[test]
fn a_realtime_answer_later_than_dt_is_a_counted_deadline_miss_and_the_robots_stop() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("late");
    let scenario = fig3_holding(dir.path());
    // Replies held 250 ms, 2.5 dt: each one misses its tick's deadline.
    let o = sil(&[
        "--scenario",
        scenario.to_str().unwrap(),
        "--realtime",
        "--ticks",
        "60",
        "--faults",
        "delay=250,delay_p=0.05",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let s = summary_of(&out);
    let misses = s["pacing"]["deadline_misses"].as_u64().unwrap();
    let delayed = s["faults"]["delayed"].as_u64().unwrap();
    assert!(misses >= 1 && misses <= delayed, "{s}");
    assert_eq!(s["link_counters"]["timeouts"].as_u64().unwrap(), misses);
    let (h, rows) = read_csv(&out.join("ticks.csv"));
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let (tick, ux, uy, status) = (col("tick"), col("ux"), col("uy"), col("status"));
    let mut stopped = std::collections::BTreeSet::new();
    for r in rows.iter().filter(|r| r[status] == "no_reply") {
        assert_eq!(
            (r[ux].parse::<f64>().unwrap(), r[uy].parse::<f64>().unwrap()),
            (0.0, 0.0)
        );
        stopped.insert(r[tick].clone());
    }
    assert_eq!(
        stopped.len() as u64,
        misses,
        "every missed tick stops every robot"
    );
}

#[test]
fn a_bad_faults_flag_names_the_key_and_exits_2() {
    for (spec, want) in [
        ("corrupt=1.2", "corrupt: 1.2 is not a probability in [0, 1]"),
        (
            "delay=abc",
            "delay: \"abc\" is not a whole number of milliseconds",
        ),
        ("loss=0.1", "loss: unknown key"),
    ] {
        let o = sil(&["--link", "inproc", "--faults", spec]);
        assert_eq!(o.status.code(), Some(2), "{spec}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{spec}: {err}");
    }
}

#[test]
fn a_planner_killed_mid_run_is_restarted_and_the_run_completes() {
    let (k, ticks) = (40, 120);
    let log = run_killing_the_planner_at(k, ticks, 3).unwrap();
    assert_eq!(log.ticks.len(), ticks as usize);
    assert_eq!((log.planner_restarts, log.timeouts), (1, 0));
    let restart: Vec<&Event> = log
        .events
        .iter()
        .filter(|e| e.kind == EventKind::PlannerRestartFailsafe)
        .collect();
    assert_eq!(restart.len(), 4, "one per robot");
    assert!(restart.iter().all(|e| e.tick == k));
    assert!(
        restart[0].detail.contains("closed") && restart[0].detail.contains("exited (signal: 9"),
        "{:?}",
        restart[0]
    );
    // That tick every robot stood still; the next ones are planned again and the robots move
    // (Infeasible is a plan too: the restarted planner's priors are wide, and a standoff's
    // bound on them may be out of reach for a tick).
    let at = |t: u32| &log.ticks[t as usize];
    assert_eq!(at(k).answer, Answer::NoReply);
    assert!(at(k).robots.iter().all(|r| r.applied == [0.0, 0.0]));
    assert!(matches!(
        at(k + 1).answer,
        Answer::Planned(
            Status::Solved
                | Status::IterationLimit
                | Status::Stalled
                | Status::Infeasible
                | Status::BudgetExhausted
        )
    ));
    assert!((k + 1..ticks).any(|t| at(t).robots.iter().any(|r| r.applied != [0.0, 0.0])));
    // Every tick before and after was answered.
    assert!((0..ticks)
        .filter(|&t| t != k)
        .all(|t| matches!(at(t).answer, Answer::Planned(_))));
}

/// two-jammers seeds 63 and 188 each had one host tick (f64) that ran to the iteration cap: its
/// KKT residual held at 1.045·10⁻⁸ against the tolerance's 10⁻⁸ for 25 iterations of cut
/// steps. The floor stop's converged end (`planner::solver::Settings::floor_rules`, in f64
/// under every limits but the paper's) ends such a tick `Solved` (docs/PERFORMANCE.md, "The
/// start of a tick, and the floor rules under every formulation"); every tick of both runs
/// ends Solved or Infeasible.
#[test]
fn two_jammers_runs_that_stalled_at_the_floor_end_every_tick_solved_or_infeasible() {
    let dir = tempfile::tempdir().unwrap();
    for seed in ["63", "188"] {
        let out = dir.path().join(seed);
        ok(&sil(&[
            "--link",
            "inproc",
            "--scenario",
            "two-jammers",
            "--seed",
            seed,
            "--no-plots",
            "--no-mcap",
            "--out",
            out.to_str().unwrap(),
        ]));
        let summary = summary_of(&out);
        let status = summary["solver"]["status"]
            .as_object()
            .expect("solver.status");
        for (kind, n) in status {
            assert!(
                kind == "solved" || kind == "infeasible",
                "seed {seed}: {n} ticks {kind} ({status:?})"
            );
        }
    }
}
