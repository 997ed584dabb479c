//! HIL under QEMU: the firmware image (f32) serves the default scenario (fig3) over its emulated
//! UART, through the same run loop as `vigil sil`; the host's f64 planner, fed the very TickInputs
//! the run sent, agrees with every status and every command to 1e-2 m/s (on a tick whose
//! objective is flat, see [`FLAT_OBJECTIVE`], with the objective value instead); `vigil hil
//! --qemu` writes the outputs with the instruction counts.
//!
//! Needs `qemu-system-arm`. Without it the tests are ignored (`cfg(qemu_missing)`, set by
//! build.rs), unless `CI` is set, in which case they run and fail.
#![allow(
    clippy::cast_possible_truncation,
    reason = "a cycle count read from JSON, far below u64::MAX"
)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use hil_sim::link::serial::SerialLink;
use hil_sim::scenario::{Scenario, DEFAULT_SCENARIO};
use hil_sim::session::{run, Answer, RunOptions};
use planner::solver::Status as SolverStatus;
use planner::tick::{Planner, TickStatus};
use planner::wire::{parse_config, parse_tick};
use protocol::units::mps_from_mm_s;
use protocol::Status;
use qemu_link::INSTRUCTIONS_PER_COST_COUNT;

/// Ticks of the QEMU runs.
const TICKS: u32 = 60;
/// Largest difference allowed between the firmware's (f32, quantised to mm/s) and the host's
/// (f64) command components (m/s), the 1e-2 — except on a tick where the objective is
/// flat ([`FLAT_OBJECTIVE`]).
const COMMAND_TOLERANCE: f64 = 1e-2;
/// A tick whose objective values agree to this (relative) although a command component
/// differs by more than [`COMMAND_TOLERANCE`] is a flat tick: the minimiser is not pinned
/// down at the solvers' KKT tolerance, and both commands are equally good. fig3 has one,
/// tick 13: robot 2's x command is 0.958 m/s on the firmware and 0.9684 m/s on the host
/// (0.0104), with objectives 0.3918024 and 0.39180231 (2·10⁻⁷ apart). The objective is flat
/// towards the bound u_max = 1 (an f64 solve to 1e-12 gives 1.00000 from either command, with
/// an objective only 1.6·10⁻⁶ lower than the host's): with a gradient of ~10⁻⁵ along x, the
/// log barrier at μ_end = 10⁻⁷ holds an iterate ~10⁻² inside the bound, and where exactly
/// depends on the rounding of the iterates (f32 takes 6 Newton iterations there, f64 4). The
/// f32 planner on the host (hil-sim's `InProcLink<f32>`) gives the firmware's command there
/// too (over the 60 ticks its commands equal the firmware's but for 1 mm/s once), so this is
/// f32 against f64, not the firmware build. 1e-6 is ten times the f32 rounding of the
/// objective; tick 13's gap is 6·10⁻⁸.
const FLAT_OBJECTIVE: f64 = 1e-6;
/// Even on a flat tick, no component may differ by more than this (m/s).
const FLAT_COMMAND_TOLERANCE: f64 = 5e-2;
/// The image, built once per test binary (see `qemu_link::firmware_for_test`).
fn firmware() -> Option<PathBuf> {
    qemu_link::firmware_for_test("HIL under QEMU")
}

/// The `vigil` binary, beside this test's executable (target/<profile>/deps/hil-… → ../vigil).
fn host() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let host = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps")
        .join("vigil");
    assert!(host.is_file(), "{} is missing", host.display());
    host
}

fn host_status(s: SolverStatus) -> Status {
    match s {
        SolverStatus::Solved => Status::Solved,
        SolverStatus::IterationLimit => Status::IterationLimit,
        SolverStatus::Infeasible => Status::Infeasible,
        SolverStatus::Stalled => Status::Stalled,
        SolverStatus::NumericalFault => Status::NumericalFault,
        SolverStatus::BudgetExhausted => Status::BudgetExhausted,
    }
}

#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn fig3_under_qemu_matches_the_host_f64_planner_on_the_same_inputs() {
    let Some(elf) = firmware() else { return };
    let s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
    let opts = RunOptions {
        ticks: TICKS,
        timeout: Duration::from_secs(2),
        // The firmware's own default (f32); the f64 replay below works to the same.
        tolerance: Some(1e-6),
        // The Config goes as the image plans it (its HelloAck's features): the replay below
        // uses the Config as sent.
        allow_missing_features: true,
        ..RunOptions::for_scenario(&s)
    };
    // A fresh team key, its record loaded into the image's key address.
    let mut link = SerialLink::boot_qemu(&elf).expect("boot QEMU");
    let started = Instant::now();
    let log = run(&s, &mut link, &opts, &mut |_| {})
        .unwrap_or_else(|e| panic!("{e}; console: {:#?}", link.qemu_link().console()));
    let wall = started.elapsed();

    assert_eq!(log.link.to_string(), "qemu");
    assert_eq!(log.ticks.len(), TICKS as usize);
    assert_eq!(log.exchanges.len(), TICKS as usize);
    // Every tick got its command; the link was clean.
    assert_eq!(log.timeouts, 0);
    assert_eq!(log.stale_replies, 0);
    assert_eq!(log.link_stats.decoder.bad_crc, 0, "CRC errors");
    assert_eq!(log.link_stats.decoder.errors(), 0, "decode errors");
    assert_eq!(log.link_stats.frames_received, u64::from(TICKS) + 2);

    // The host planner under the Config as sent. fig3 asks for `belief = "posterior"`, which
    // the shipped image plans (docs/PERFORMANCE.md, "The zone belief in the image": worst
    // 0.0010 m/s over these 60 ticks, 3 of them Infeasible after the belief moved); an image
    // built without the zone belief says so in its HelloAck, and the session then sends
    // `belief = "prior"`, what it plans with, and records it.
    let expected: &[&str] = if log.planner_features.belief {
        &[]
    } else {
        &["belief"]
    };
    let without: Vec<&str> = log.planned_without.iter().map(|m| m.field).collect();
    assert_eq!(without, expected, "planned without what the image lacks");
    let config = parse_config::<f64>(&log.wire_config).unwrap();
    let mut host = Planner::<f64>::new(config).unwrap();
    let mut worst = 0.0f64;
    let mut flat_ticks = Vec::new();
    let mut statuses = std::collections::BTreeMap::<String, u32>::new();
    for (k, (x, t)) in log.exchanges.iter().zip(&log.ticks).enumerate() {
        let fw = x
            .output
            .as_ref()
            .unwrap_or_else(|| panic!("tick {k}: no TickOutput"));
        assert!(matches!(t.answer, Answer::Planned(_)), "tick {k}");
        assert_eq!(
            fw.commands.len(),
            s.robots.len(),
            "tick {k}: one command each"
        );
        assert!(
            fw.telemetry.cost > 0,
            "tick {k}: the SysTick cost clock runs"
        );
        let out = host
            .tick(&parse_tick::<f64>(x.seq, &x.input))
            .unwrap_or_else(|e| panic!("tick {k}: the host refused the input: {e:?}"));
        let TickStatus::Planned(status) = out.status else {
            panic!("tick {k}: the host did not plan: {:?}", out.status)
        };
        assert_eq!(fw.telemetry.status, host_status(status), "tick {k}: status");
        *statuses.entry(t.answer.as_str().into()).or_default() += 1;
        let objective_gap = (f64::from(fw.telemetry.objective) - out.objective).abs()
            / out.objective.abs().max(1.0);
        let flat = objective_gap <= FLAT_OBJECTIVE;
        for (i, (c, h)) in fw.commands.iter().zip(&out.commands).enumerate() {
            for (d, (&fw_mm_s, &host_mps)) in c.vel_mm_s.iter().zip(h).enumerate() {
                let fw_mps = f64::from(mps_from_mm_s(fw_mm_s));
                let diff = (fw_mps - host_mps).abs();
                worst = worst.max(diff);
                if diff <= COMMAND_TOLERANCE {
                    continue;
                }
                flat_ticks.push((k, i, d, diff, objective_gap));
                assert!(
                    flat && diff <= FLAT_COMMAND_TOLERANCE,
                    "tick {k}, robot {i}, axis {d}: firmware {fw_mps} vs host {host_mps} m/s, \
                     objectives {} vs {} (relative gap {objective_gap:.1e})",
                    fw.telemetry.objective,
                    out.objective
                );
            }
        }
    }
    let mut costs: Vec<u32> = log.ticks.iter().map(|t| t.cost).collect();
    costs.sort_unstable();
    println!(
        "fig3 under QEMU, {TICKS} ticks in {:.2} s: statuses {statuses:?}; worst |u_fw - u_host| \
         {worst:.4} m/s; components over {COMMAND_TOLERANCE} m/s on flat ticks (tick, robot, \
         axis, diff, objective gap): {flat_ticks:?}; SysTick counts per tick p50 {} max {}",
        wall.as_secs_f64(),
        costs[costs.len().div_ceil(2) - 1],
        costs[costs.len() - 1]
    );
}

/// The median tick under QEMU may cost at most this many instructions (issue #15: 520 840
/// before the warm start's repair, 325 880 with it, without the zone belief; 355 760 with the
/// belief in the image; 245 680 with the constraint screening in it too, docs/PERFORMANCE.md
/// "Safe constraint screening in the image": 420 000 before it; 215 160 with the start's passes
/// over the kept constraints and the repair before the blends, docs/PERFORMANCE.md, "The start
/// of a tick, and the floor rules under every formulation": 300 000 before them; 184 680 with
/// the multiplier step's rows, one exponential, the cone tip's rest first and the answer's
/// values from the loop, "A pass fewer per iteration": 250 000 before them).
const FIG3_P50_INSTRUCTIONS: u64 = 225_000;
/// The worst tick under QEMU may cost at most this many (1 223 040 before the repair,
/// 1 134 680 with it; 1 400 040 with the belief, at a tick two after its first jamming onset,
/// phase 1 and the refinement: docs/PERFORMANCE.md, "The zone belief in the image"; 1 117 480
/// with the screening: 1 500 000 before it; 959 840 with the near start after an unsolved
/// tick and 928 600 as the session ended, docs/PERFORMANCE.md, "The start of a tick, and the
/// floor rules under every formulation": 1 300 000 before them; 888 360 with the multiplier
/// step's rows and the cone tip's rest first: 1 100 000 before them).
const FIG3_MAX_INSTRUCTIONS: u64 = 1_050_000;
/// At most this many of fig3's 300 ticks may end `Stalled` (the best strictly feasible iterate,
/// at f32's floor: 0 without the belief, 2 with it).
const FIG3_MAX_STALLED: usize = 3;

/// Issue #15's bounds on the default scenario's whole run (300 ticks) under QEMU, by the
/// deterministic SysTick counts: no tick stops at the iteration cap (at most
/// [`FIG3_MAX_STALLED`] stall), the median tick costs at most [`FIG3_P50_INSTRUCTIONS`] and the
/// worst at most [`FIG3_MAX_INSTRUCTIONS`] (main before the warm-tick rules of
/// `Settings::fast_warm`: 4 ticks at the cap, 778 280 / 4 491 400; docs/PERFORMANCE.md, "Where a
/// warm tick's iterations go"). The issue's "worst within 3× the median" is printed, not
/// asserted: it held at 2.35× until the repair lowered the median and not the worst tick
/// (3.46× on the image without the belief, 3.94× with it).
#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn fig3_under_qemu_has_no_tick_at_the_cap_and_keeps_its_instruction_counts() {
    let Some(elf) = firmware() else { return };
    let s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
    let log = run_as_the_image_plans(&elf, &s);
    assert!(log.planned_without.is_empty(), "{:?}", log.planned_without);
    let mut stalled = Vec::new();
    for (k, x) in log.exchanges.iter().enumerate() {
        let fw = x.output.as_ref().expect("a TickOutput");
        assert!(
            fw.telemetry.status != Status::IterationLimit,
            "tick {k}: at the cap after {} iterations",
            fw.telemetry.iterations
        );
        if fw.telemetry.status == Status::Stalled {
            stalled.push(k);
        }
    }
    assert!(
        stalled.len() <= FIG3_MAX_STALLED,
        "Stalled ticks {stalled:?}"
    );
    let mut costs: Vec<u64> = log
        .ticks
        .iter()
        .map(|t| u64::from(t.cost) * INSTRUCTIONS_PER_COST_COUNT)
        .collect();
    costs.sort_unstable();
    let (p50, max) = (costs[costs.len().div_ceil(2) - 1], costs[costs.len() - 1]);
    println!(
        "fig3 under QEMU, {} ticks: none at the cap, Stalled {stalled:?}; instructions p50 \
         {p50} max {max} (max {:.2}× p50)",
        s.ticks,
        max as f64 / p50 as f64
    );
    assert!(
        p50 <= FIG3_P50_INSTRUCTIONS,
        "instructions per tick: p50 {p50} > {FIG3_P50_INSTRUCTIONS}"
    );
    assert!(
        max <= FIG3_MAX_INSTRUCTIONS,
        "instructions per tick: max {max} > {FIG3_MAX_INSTRUCTIONS}"
    );
}

#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn host_hil_qemu_writes_the_sil_outputs_with_instruction_counts() {
    let Some(elf) = firmware() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // fig3 as a user runs it: the image has the zone belief that fig3 asks for
    // (`belief = "posterior"`), so nothing is missing and no opt-in is needed.
    let o = Command::new(host())
        .args(["hil", "--qemu", "--elf"])
        .arg(&elf)
        .args(["--ticks", "50", "--out"])
        .arg(&out)
        .output()
        .expect("run vigil hil");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "vigil hil failed: {}\nstdout:\n{stdout}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains("emulated instructions per tick"),
        "{stdout}"
    );
    for f in hil_sim::report::output::FILES {
        assert!(out.join(f).is_file(), "{f} missing");
    }

    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["link"], "qemu");
    assert_eq!(summary["scenario"], "fig3");
    assert_eq!(summary["ticks"], 50);
    // What the image can plan, from its HelloAck: the belief, not the rescue (flash:
    // firmware/mcu/Cargo.toml). fig3 went as asked; a Config asking for the rescue is refused
    // before it starts, naming the field, unless run as the image plans it (recorded).
    assert_eq!(summary["planner_features"]["belief"], true, "{summary}");
    assert_eq!(summary["planner_features"]["rescue"], false, "{summary}");
    assert_eq!(summary["planned_without"], serde_json::json!([]));
    let fig3 = Scenario::builtin_text(DEFAULT_SCENARIO).expect("fig3's TOML");
    let rescue = dir.path().join("rescue.toml");
    fs::write(
        &rescue,
        fig3.replacen("\nseed = ", "\njammed = \"rescue\"\nseed = ", 1),
    )
    .unwrap();
    let hil = |extra: &[&str], out: &str| {
        Command::new(host())
            .args(["hil", "--qemu", "--elf"])
            .arg(&elf)
            .args([
                "--ticks",
                "1",
                "--force",
                "--no-plots",
                "--no-mcap",
                "--scenario",
            ])
            .arg(&rescue)
            .args(extra)
            .arg("--out")
            .arg(dir.path().join(out))
            .output()
            .expect("run vigil hil")
    };
    let refused = hil(&[], "refused");
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success(),
        "ran without the opt-in: {stderr}"
    );
    assert!(
        stderr.contains("`jammed = \"rescue\"` needs the planner feature `rescue`"),
        "{stderr}"
    );
    let allowed = hil(&["--allow-missing-features"], "allowed");
    assert!(
        allowed.status.success(),
        "{}",
        String::from_utf8_lossy(&allowed.stderr)
    );
    let allowed: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.path().join("allowed/summary.json")).unwrap())
            .unwrap();
    assert_eq!(
        allowed["planned_without"][0]["field"], "jammed",
        "{allowed}"
    );
    assert_eq!(
        allowed["planned_without"][0]["planned"], "ignore",
        "{allowed}"
    );
    let status = summary["solver"]["status"].as_object().unwrap();
    let planned: u64 = Answer::PLANNED
        .iter()
        .filter_map(|a| status.get(a.as_str()).and_then(|v| v.as_u64()))
        .sum();
    assert_eq!(planned, 50, "every tick got its command: {status:?}");
    let link = &summary["link_counters"];
    assert_eq!(link["crc_errors"], 0);
    assert_eq!(link["decode_errors"], 0);
    // A fresh key for the run, loaded into the image's key record: authenticated.
    assert_eq!(link["link_auth"], "hmac-sha256-64");
    assert_eq!(link["auth_failed"], 0);
    assert_eq!(link["timeouts"], 0);
    let p50 = summary["instructions_p50"]
        .as_u64()
        .expect("instructions_p50");
    let max = summary["instructions_max"]
        .as_u64()
        .expect("instructions_max");
    assert!(0 < p50 && p50 <= max, "p50 {p50}, max {max}");
    // The tick cost is in SysTick counts; the instructions are 40 per count.
    let cost_p50 = summary["tick_cost"]["p50"].as_f64().unwrap() as u64;
    assert_eq!(p50, cost_p50 * INSTRUCTIONS_PER_COST_COUNT);

    let mut r = csv::Reader::from_path(out.join("ticks.csv")).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    // By name: the exact-risk columns (p_sensing_*, p_jam_*) come after it.
    let column = header
        .iter()
        .position(|h| h == "instructions")
        .unwrap_or_else(|| panic!("no instructions column in {header:?}"));
    let mut seen = Vec::new();
    for rec in r.records() {
        let rec = rec.unwrap();
        let n: u64 = rec[column].parse().expect("an instruction count");
        assert!(
            n > 0 && n.is_multiple_of(INSTRUCTIONS_PER_COST_COUNT),
            "{n}"
        );
        seen.push(n);
    }
    assert_eq!(seen.len(), 50 * 4, "one row per tick and robot");
    assert_eq!(seen.iter().copied().max(), Some(max));
}

/// Issue #15's "no tick of the built-in scenarios stops at the iteration cap", for the f32
/// firmware under QEMU: every built-in scenario but fig3 (the test above), seed 1, its whole
/// run. (Before the stagnation rule of `Settings::fast_warm`, with the warm start's repair,
/// two-jammers had 5 ticks at the cap: docs/PERFORMANCE.md, "The stagnation rule".)
#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn every_other_builtin_scenario_under_qemu_has_no_tick_at_the_cap() {
    let Some(elf) = firmware() else { return };
    for (name, _) in hil_sim::scenario::BUILTIN {
        if *name == DEFAULT_SCENARIO {
            continue;
        }
        let s = Scenario::builtin(name).unwrap().unwrap();
        let log = run_as_the_image_plans(&elf, &s);
        let capped: Vec<usize> = log
            .exchanges
            .iter()
            .enumerate()
            .filter(|(_, x)| {
                x.output
                    .as_ref()
                    .is_some_and(|o| o.telemetry.status == Status::IterationLimit)
            })
            .map(|(k, _)| k)
            .collect();
        println!("{name}: {} ticks, at the cap {capped:?}", s.ticks);
        assert!(capped.is_empty(), "{name}: ticks at the cap {capped:?}");
    }
}

/// `s`'s whole run with the firmware image `elf` under QEMU, as the image plans it (its
/// HelloAck's features: a field it lacks is sent as what it plans), every tick answered.
fn run_as_the_image_plans(elf: &Path, s: &Scenario) -> hil_sim::session::RunLog {
    let opts = RunOptions {
        timeout: Duration::from_secs(2),
        allow_missing_features: true,
        ..RunOptions::for_scenario(s)
    };
    let mut link = SerialLink::boot_qemu(elf).expect("boot QEMU");
    let log = run(s, &mut link, &opts, &mut |_| {}).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; console: {:#?}",
            s.name,
            link.qemu_link().console()
        )
    });
    assert_eq!(log.exchanges.len(), s.ticks as usize, "{}", s.name);
    log
}
