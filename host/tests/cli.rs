//! The `host` command line: scenario listing and refusal of invalid scenarios. (Also makes
//! `cargo test --workspace` build the `host` binary that tests/sil.rs runs.)

use assert_cmd::Command;

#[test]
fn scenarios_lists_every_builtin_with_a_description() {
    let out = Command::cargo_bin("host")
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
    let out = Command::cargo_bin("host")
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

    let out = Command::cargo_bin("host")
        .unwrap()
        .args(["sil", "--scenario", "no-such-scenario"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr).unwrap().contains("fig3"));
}
