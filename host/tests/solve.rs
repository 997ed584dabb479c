//! `vigil solve`: the output contract, and refusal of bad problem files with the field named
//! and exit code 2.

use assert_cmd::Command;

const EXAMPLE: &str = include_str!("../../examples/problem-4robots.json");

fn solve(text: &str) -> std::process::Output {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("p.json");
    std::fs::write(&file, text).unwrap();
    Command::cargo_bin("vigil")
        .unwrap()
        .arg("solve")
        .arg(&file)
        .output()
        .unwrap()
}

#[test]
fn the_example_is_solved_and_every_output_field_is_there() {
    let out = solve(EXAMPLE);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "Solved");
    let commands = v["commands"].as_array().unwrap();
    assert_eq!(commands.len(), 4);
    // The example's limits: ‖u‖ ≤ 1 m/s, ‖u − velocity‖ ≤ 2 m/s² · 0.1 s.
    let velocities = [[0.5, 0.0], [0.0, 0.0], [0.0, -0.3], [0.2, 0.2]];
    for (c, v0) in commands.iter().zip(velocities) {
        let u: Vec<f64> = c
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(u[0].hypot(u[1]) <= 1.0, "{u:?}");
        assert!(
            (u[0] - v0[0]).hypot(u[1] - v0[1]) <= 0.2 + 1e-9,
            "{u:?} from {v0:?}"
        );
    }
    // 4 robots × (1 sensing zone + 2 standoffs + speed + accel): the flyable formulation's
    // default standoff (0.5 m) from each of the 2 targets; 4 × 3 neighbours × 1 comm zone,
    // 6 pairs.
    let constraints = v["constraints"].as_array().unwrap();
    assert_eq!(constraints.len(), 4 * 5 + 12 + 6);
    for kind in [
        "sensing",
        "standoff",
        "speed",
        "accel",
        "comm",
        "separation",
    ] {
        assert!(
            constraints.iter().any(|c| c["kind"] == kind),
            "no {kind} constraint"
        );
    }
    assert!(constraints
        .iter()
        .all(|c| c["value"].as_f64().unwrap() >= -1e-9));
    assert!(v["kkt_residual"].as_f64().unwrap() <= 1e-8);
    for key in ["objective", "iterations", "solve_time_us", "traces", "risk"] {
        assert!(!v[key].is_null(), "{key} missing");
    }
}

#[test]
fn bad_files_are_refused_naming_the_field_with_exit_code_2() {
    let cases = [
        (
            EXAMPLE.replace("\"dt\": 0.1", "\"dt\": -0.1"),
            "dt: must be > 0",
        ),
        (
            EXAMPLE.replace(
                "[[0.1, 0.0], [0.0, 0.1]], \"radius\"",
                "[[0.1, 0.3], [0.3, 0.1]], \"radius\"",
            ),
            "sensing_zones[0].cov: not positive definite",
        ),
        (
            EXAMPLE.replace("\"eps\": 0.9", "\"eps\": 1.5"),
            "comm_zones[0].eps: out of range",
        ),
        (
            EXAMPLE.replace("\"radius\": 0.8", "\"radius\": \"far\""),
            "sensing_zones[0].radius",
        ),
        (
            EXAMPLE.replace("\"limits\": {", "\"u_max\": 1.0, \"limits\": {"),
            "u_max: moved: write the bound as `[limits] speed",
        ),
        (
            EXAMPLE.replace("\"dt\"", "\"dtt\""),
            "dtt: unknown field, did you mean `dt`?",
        ),
        (
            EXAMPLE.replace("\"control\": \"norm\"", "\"control\": \"sq\""),
            "control: \"sq\" is now spelled \"squared\"",
        ),
        ("{ not json".to_string(), "key must be a string"),
    ];
    for (text, want) in cases {
        let out = solve(&text);
        assert_eq!(out.status.code(), Some(2), "{want}");
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains(want), "expected {want:?} in {err:?}");
        assert!(out.stdout.is_empty());
    }
}

/// `vigil solve -` reads the problem from standard input.
#[test]
fn a_problem_on_standard_input_is_solved() {
    let out = Command::cargo_bin("vigil")
        .unwrap()
        .args(["solve", "-"])
        .write_stdin(EXAMPLE)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "Solved");
}

/// Two robots 5 cm apart, one tick of at most 1 cm each, and a separation of 1 m: no command
/// satisfies it. The answer (the least-violation command) is printed, and the exit code is 3.
#[test]
fn an_infeasible_problem_prints_its_answer_and_exits_3() {
    let problem = r#"{"dt": 0.1, "formulation": "paper", "limits": {"speed": 0.1},
        "w_trace": 1.0, "w_control": 0.001,
        "robots": [[0.0, 0.0], [0.05, 0.0]],
        "targets": [{"mean": [3.0, 0.5], "cov": [[0.5, 0.0], [0.0, 0.5]]}],
        "comm_range": 4.0, "min_separation": 1.0}"#;
    let out = solve(problem);
    assert_eq!(out.status.code(), Some(3));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "Infeasible");
    let commands = v["commands"].as_array().unwrap();
    assert_eq!(commands.len(), 2);
}

/// A work budget too small for the solve to converge: the answer is the best feasible iterate,
/// the status says the budget ran out, the work used is within it, and the exit code is 0 (a
/// stop at a limit, like IterationLimit).
#[test]
fn a_work_budget_that_runs_out_gives_budget_exhausted_and_exit_0() {
    let mut v: serde_json::Value = serde_json::from_str(EXAMPLE).unwrap();
    let full = solve(EXAMPLE);
    let full: serde_json::Value = serde_json::from_slice(&full.stdout).unwrap();
    let full_work = full["work"].as_u64().unwrap();
    assert!(full_work > 0);
    let budget = full_work / 4;
    v["work_budget"] = serde_json::json!(budget);
    v["second_start"] = serde_json::json!(false);
    let out = solve(&v.to_string());
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["status"], "BudgetExhausted");
    assert!(r["work"].as_u64().unwrap() <= budget, "{r}");
    assert!(r["constraints"]
        .as_array()
        .unwrap()
        .iter()
        .all(|c| c["value"].as_f64().unwrap() >= 0.0));
}
