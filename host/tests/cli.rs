//! The `vigil` command line: scenario listing and refusal of invalid scenarios. (Also makes
//! `cargo test --workspace` build the `vigil` binary that tests/sil.rs runs.)

use assert_cmd::Command;

/// Runs `vigil ARGS…` to the end.
fn host(args: &[&str], out: Option<&std::path::Path>) -> std::process::Output {
    let mut cmd = Command::cargo_bin("vigil").unwrap();
    cmd.args(args);
    if let Some(dir) = out {
        cmd.arg("--out").arg(dir);
    }
    cmd.output().unwrap()
}

#[test]
fn scenarios_lists_every_builtin_with_a_description() {
    let out = Command::cargo_bin("vigil")
        .unwrap()
        .arg("scenarios")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for name in ["fig3", "fig2", "line", "random-walk"] {
        let line = text
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("{name} missing from:\n{text}"));
        assert!(line.len() > name.len() + 10, "{line}");
    }
}

#[test]
fn an_invalid_scenario_file_is_refused_naming_file_and_field_and_nothing_runs() {
    let dir = tempfile::tempdir().unwrap();
    let text = include_str!("../../scenarios/fig3.toml").replace("eps = 0.99", "eps = 0.2");
    let file = dir.path().join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let out_dir = dir.path().join("out");
    let out = Command::cargo_bin("vigil")
        .unwrap()
        .args(["sil", "--link", "inproc", "--scenario"])
        .arg(&file)
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("bad.toml: comm_zones[0].eps: out of range"),
        "{err}"
    );
    assert!(!out_dir.exists(), "nothing starts");

    let out = Command::cargo_bin("vigil")
        .unwrap()
        .args(["sil", "--scenario", "no-such-scenario"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr).unwrap().contains("fig3"));
}

#[test]
fn experiment_fig2_writes_the_figure_the_table_and_each_rows_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = host(&["experiment", "fig2"], Some(dir.path()));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    // The table's three rows, as printed and as written.
    for row in [
        "| 1 | Σ = 0.05 I, ε₁ = 0.02 |",
        "| 2 | Σ = 0.2 I",
        "| 3 | Σ = 0.05 I, ε₁ = 0.002 |",
    ] {
        assert!(stdout.contains(row), "{row} missing from:\n{stdout}");
    }
    let md = std::fs::read_to_string(dir.path().join("table.md")).unwrap();
    assert!(stdout.contains(md.trim()), "stdout differs from table.md");
    let csv = std::fs::read_to_string(dir.path().join("table.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert!(
        csv.starts_with("row,label,planner,seed,min_distance_to_zone_mean_m"),
        "{csv}"
    );
    let png = std::fs::read(dir.path().join("figure.png")).unwrap();
    assert!(png.starts_with(&[0x89, b'P', b'N', b'G']));
    for row in ["row1", "row2", "row3"] {
        assert!(dir.path().join(row).join("summary.json").is_file(), "{row}");
    }
}

#[test]
fn sweep_writes_every_planner_with_intervals_and_refuses_zero_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = host(
        &[
            "sweep",
            "--scenario",
            "fig2",
            "--runs",
            "3",
            "--ticks",
            "40",
        ],
        Some(dir.path()),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    for p in ["| risk-aware |", "| risk-neutral |", "| worst-case |"] {
        assert!(stdout.contains(p), "{p} missing from:\n{stdout}");
    }
    assert!(stdout.contains(" ± "), "{stdout}");
    let runs = std::fs::read_to_string(dir.path().join("runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 1 + 3 * 3, "{runs}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("sweep.json")).unwrap())
            .unwrap();
    assert_eq!(json["variants"].as_array().unwrap().len(), 3);
    assert_eq!(json["variants"][0]["mean_trace"]["n"], 3);

    let out = host(&["sweep", "--runs", "0"], None);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr).unwrap().contains("--runs"));
    let out = host(&["sweep", "--planner", "cautious"], None);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr).unwrap().contains("cautious"));
}

/// `vigil scenarios show NAME` prints the built-in TOML as compiled in, which loads as the
/// scenario; `--experiment` picks the experiment of the same name; an unknown name exits 2.
#[test]
fn scenarios_show_prints_a_builtin_scenario_or_experiment() {
    let out = host(&["scenarios", "show", "fig2-aniso"], None);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let s = hil_sim::scenario::Scenario::from_toml(&text).unwrap();
    assert_eq!(s.name, "fig2-aniso");
    let out = host(&["scenarios", "show", "fig3", "--experiment"], None);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("[[rows]]"), "{text}");
    let out = host(&["scenarios", "show", "fig9"], None);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr).unwrap().contains("\"fig9\""));
}

/// `--ticks 0` is refused before anything runs (it used to run nothing and overwrite the
/// previous outputs with empty ones), as `ticks = 0` in a scenario file is.
#[test]
fn zero_ticks_are_refused_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    for cmd in [
        &["sil", "--link", "inproc", "--ticks", "0"][..],
        &["sweep", "--runs", "2", "--ticks", "0"],
    ] {
        let out_dir = dir.path().join(cmd[0]);
        let out = host(cmd, Some(&out_dir));
        assert_eq!(out.status.code(), Some(2), "{cmd:?}");
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains("--ticks"), "{err}");
        assert!(!out_dir.exists(), "{cmd:?} wrote {}", out_dir.display());
    }
}

/// An experiment's base scenario can be a user's file, relative to the experiment file.
#[test]
fn an_experiment_runs_rows_over_a_user_scenario_file() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = include_str!("../../scenarios/line.toml")
        .replace("name = \"line\"", "name = \"mine\"")
        .replace("ticks = 200", "ticks = 40");
    assert!(scenario.contains("name = \"mine\""));
    std::fs::create_dir(dir.path().join("exp")).unwrap();
    std::fs::write(dir.path().join("exp/mine.toml"), scenario).unwrap();
    let experiment = "name = \"mine-w2\"\ntitle = \"two control weights\"\n\
                      scenario = \"mine.toml\"\nsnapshots = [1.0, 3.0]\n\n\
                      [[rows]]\nlabel = \"w2 = 1e-3\"\nset = { w_control = 1e-3 }\n\n\
                      [[rows]]\nlabel = \"w2 = 1e-2\"\nset = { w_control = 1e-2 }\n";
    let file = dir.path().join("exp/w2.toml");
    std::fs::write(&file, experiment).unwrap();
    let out_dir = dir.path().join("out");
    let out = host(&["experiment", file.to_str().unwrap()], Some(&out_dir));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = std::fs::read_to_string(out_dir.join("table.md")).unwrap();
    assert!(
        table.contains("w2 = 1e-3") && table.contains("w2 = 1e-2"),
        "{table}"
    );
    assert!(out_dir.join("row2/ticks.csv").is_file());
    // A base that is neither built in nor a file is refused, naming the field.
    std::fs::write(&file, experiment.replace("mine.toml", "gone.toml")).unwrap();
    let out = host(
        &["experiment", file.to_str().unwrap()],
        Some(&dir.path().join("o2")),
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("scenario: \"gone.toml\" is neither"), "{err}");
}

/// Runs never overwrite each other: a second `sil` into the same `--out` is refused (exit 2,
/// naming `--out`) and leaves the first run's files as they were; `--force` writes into it.
#[test]
fn a_second_run_into_a_used_out_is_refused_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args = ["sil", "--link", "inproc", "--ticks", "5"];
    let first = host(&args, Some(&out));
    assert_eq!(first.status.code(), Some(0), "{first:?}");
    let summary = std::fs::read(out.join("summary.json")).unwrap();
    let second = host(&args, Some(&out));
    assert_eq!(second.status.code(), Some(2));
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(err.contains("--out:") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), summary);
    let forced = host(&[&args[..], &["--force"]].concat(), Some(&out));
    assert_eq!(forced.status.code(), Some(0), "{forced:?}");
}

fn ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `--set KEY=V1,V2` sweeps a scenario field: every point runs every planner on the same
/// seeds; the table, runs.csv and sweep.json carry the values, and each main figure is
/// plotted against the parameter. A key the scenario does not have is refused naming it.
#[test]
fn a_parameter_sweep_runs_the_grid_and_plots_each_figure_against_the_parameter() {
    let dir = tempfile::tempdir().unwrap();
    let out = host(
        &[
            "sweep",
            "--scenario",
            "fig3",
            "--runs",
            "2",
            "--ticks",
            "30",
            "--planner",
            "risk-aware,worst-case",
            "--set",
            "w_control=1e-4,3e-4,1e-3",
            "--set",
            "comm_zones.0.eps=0.95,0.99",
        ],
        Some(dir.path()),
    );
    ok(&out);
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(
        stdout.contains("| w_control | comm_zones.0.eps | planner |"),
        "{stdout}"
    );
    assert!(
        stdout.contains("| 0.0003 | 0.99 | worst-case |"),
        "{stdout}"
    );
    let runs = std::fs::read_to_string(dir.path().join("runs.csv")).unwrap();
    // 3 × 2 points × 2 planners × 2 seeds.
    assert_eq!(runs.lines().count(), 1 + 24, "{runs}");
    assert!(runs.starts_with("w_control,comm_zones.0.eps,planner,seed,"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("sweep.json")).unwrap())
            .unwrap();
    assert_eq!(
        json["grid"],
        serde_json::json!(["w_control", "comm_zones.0.eps"])
    );
    assert_eq!(json["points"].as_array().unwrap().len(), 6);
    assert_eq!(
        json["points"][5]["values"],
        serde_json::json!(["0.001", "0.99"])
    );
    assert_eq!(
        json["points"][5]["result"]["variants"][1]["mean_trace"]["n"],
        2
    );
    for figure in [
        "mean_trace",
        "rmse_m",
        "in_zone_fraction",
        "jammed_fraction",
        "min_target_distance_m",
    ] {
        let png = dir.path().join(format!("sweep-{figure}.png"));
        assert!(
            std::fs::metadata(&png).unwrap().len() > 10_000,
            "{}",
            png.display()
        );
    }
    let out = host(&["sweep", "--runs", "1", "--set", "w_contrl=1e-4"], None);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr).unwrap().contains("w_contrl"));
}

/// A sweep run as 4 shards (`--shard K/4`) and merged (`sweep merge`, the folders in any
/// order) writes the same sweep.md, sweep.json and runs.csv, byte for byte, as the sweep run
/// whole; a merge with a shard missing is refused naming it.
#[test]
fn four_shards_merged_equal_the_unsharded_sweep_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let common = [
        "sweep",
        "--scenario",
        "fig2",
        "--runs",
        "3",
        "--ticks",
        "25",
        "--set",
        "w_control=1e-4,1e-3",
    ];
    let whole = dir.path().join("whole");
    ok(&host(&common, Some(&whole)));
    let mut shards = Vec::new();
    for k in 1..=4 {
        let d = dir.path().join(format!("shard{k}"));
        let spec = format!("{k}/4");
        let mut args = common.to_vec();
        args.extend(["--shard", &spec]);
        ok(&host(&args, Some(&d)));
        assert!(d.join("shard.bin").is_file());
        shards.push(d);
    }
    let merged = dir.path().join("merged");
    let mut args = vec!["sweep", "merge"];
    let names: Vec<String> = [3, 0, 2, 1]
        .iter()
        .map(|&i: &usize| shards[i].to_str().unwrap().to_string())
        .collect();
    args.extend(names.iter().map(String::as_str));
    ok(&host(&args, Some(&merged)));
    for f in ["sweep.md", "sweep.json", "runs.csv"] {
        let (a, b) = (
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
        );
        assert!(
            a == b,
            "{f} differs between the whole sweep and the merged shards"
        );
    }
    let out = host(
        &[
            "sweep",
            "merge",
            names[0].as_str(),
            names[1].as_str(),
            names[2].as_str(),
        ],
        Some(&dir.path().join("partial")),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("missing shards: "));
}

/// A valid scenario with a suspicious start runs, after a warning that names the fields.
#[test]
fn a_suspicious_scenario_runs_with_a_warning_naming_the_fields() {
    let dir = tempfile::tempdir().unwrap();
    let text = include_str!("../../scenarios/fig3.toml")
        .replace("position = [-0.5, -4.0]", "position = [-1.5, -4.0]");
    let file = dir.path().join("crowded.toml");
    std::fs::write(&file, text).unwrap();
    let out = host(
        &[
            "sil",
            "--link",
            "inproc",
            "--ticks",
            "3",
            "--scenario",
            file.to_str().unwrap(),
        ],
        Some(&dir.path().join("out")),
    );
    ok(&out);
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("warning: ") && err.contains("robots[0] and robots[1] start 0.00 m apart"),
        "{err}"
    );
}

/// `vigil completions SHELL` prints a completion script that knows the subcommands and flags.
#[test]
fn completions_are_printed_for_each_shell() {
    for shell in ["bash", "zsh", "fish"] {
        let out = host(&["completions", shell], None);
        ok(&out);
        let text = String::from_utf8(out.stdout).unwrap();
        for word in ["sil", "sweep", "realtime", "scenario"] {
            assert!(text.contains(word), "{shell}: {word} missing");
        }
    }
    let out = host(&["completions", "tcsh"], None);
    assert_eq!(out.status.code(), Some(2));
}

/// The command is `vigil` (issue #16, finding 5: `host` is the DNS lookup tool): its usage
/// line, its version line and its bash completion name it.
#[test]
fn the_command_is_named_vigil() {
    let out = host(&["--help"], None);
    ok(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("Usage: vigil <COMMAND>"));
    let out = host(&["--version"], None);
    ok(&out);
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("vigil "));
    let out = host(&["completions", "bash"], None);
    ok(&out);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.starts_with("_vigil() {"), "{}", &text[..40]);
    assert!(text.contains("complete -F _vigil") && !text.contains("_host"));
}

/// `sil --help` and `hil --help` share one layout: each flag's help on its own line.
#[test]
fn sil_and_hil_help_share_one_layout() {
    for cmd in ["sil", "hil"] {
        let out = host(&[cmd, "--help"], None);
        ok(&out);
        let text = String::from_utf8(out.stdout).unwrap();
        let line = text
            .lines()
            .find(|l| l.contains("--scenario <SCENARIO>"))
            .unwrap_or_else(|| panic!("{cmd}: no --scenario in\n{text}"));
        assert!(line.contains("A scenario file"), "{cmd}: {line}");
    }
}

#[test]
fn port_without_a_key_or_insecure_is_refused_naming_both_flags() {
    for cmd in ["sil", "hil"] {
        let out = Command::cargo_bin("vigil")
            .unwrap()
            .args([cmd, "--port", "/dev/null", "--ticks", "1"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{cmd}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("--key FILE") && err.contains("--insecure"),
            "{cmd}: {err}"
        );
    }
    // `vigil planner` too (it serves a port).
    let out = Command::cargo_bin("vigil")
        .unwrap()
        .args(["planner", "--port", "/dev/null"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--key FILE") && err.contains("--insecure"),
        "{err}"
    );
}

#[test]
fn a_bad_key_file_is_refused_naming_the_flag_and_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.key");
    std::fs::write(&bad, "not a key\n").unwrap();
    let out = Command::cargo_bin("vigil")
        .unwrap()
        .args(["sil", "--link", "inproc", "--ticks", "1", "--key"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--key") && err.contains("64 hex digits"),
        "{err}"
    );
}

#[test]
fn key_new_writes_a_key_file_and_key_record_its_44_byte_record() {
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("team.key");
    let out = Command::cargo_bin("vigil")
        .unwrap()
        .args(["key", "new"])
        .arg(&key)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&key).unwrap();
    assert_eq!(text.len(), 65);
    assert!(text.trim_end().chars().all(|c| c.is_ascii_hexdigit()));
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&key).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600, "owner-only");
    }
    // Never overwrites.
    let again = Command::cargo_bin("vigil")
        .unwrap()
        .args(["key", "new"])
        .arg(&key)
        .output()
        .unwrap();
    assert_eq!(again.status.code(), Some(2));

    let rec = dir.path().join("keyrec.bin");
    let out = Command::cargo_bin("vigil")
        .unwrap()
        .args(["key", "record"])
        .arg(&key)
        .arg("--out")
        .arg(&rec)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes: [u8; protocol::auth::KEY_RECORD_LEN] =
        std::fs::read(&rec).unwrap().try_into().unwrap();
    let back = protocol::auth::read_key_record(&bytes).unwrap();
    assert_eq!(back, hil_sim::link::keys::read_key_file(&key).unwrap());
}

#[test]
fn the_default_inproc_run_is_authenticated_and_insecure_says_so() {
    let dir = tempfile::tempdir().unwrap();
    for (extra, want) in [(None, "hmac-sha256-64"), (Some("--insecure"), "insecure")] {
        let out_dir = dir.path().join(want);
        let mut cmd = Command::cargo_bin("vigil").unwrap();
        cmd.args(["sil", "--link", "inproc", "--ticks", "3", "--out"])
            .arg(&out_dir);
        if let Some(e) = extra {
            cmd.arg(e);
        }
        let out = cmd.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
                .unwrap();
        let link = &summary["link_counters"];
        assert_eq!(link["link_auth"], want);
        assert_eq!(link["auth_failed"], 0);
        assert_eq!(link["replayed"], 0);
    }
}
