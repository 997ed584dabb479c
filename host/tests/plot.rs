//! `vigil plot RUN`: the figures redrawn from a run folder (PNG and SVG), over a time range,
//! animated (GIF), and the refusals of a folder that cannot be read.

use std::path::Path;
use std::process::{Command, Output};

fn vigil(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vigil"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

/// A 120-tick inproc fig3 run in `dir/run`.
fn run(dir: &Path) {
    let o = vigil(
        &[
            "sil",
            "--link",
            "inproc",
            "--ticks",
            "120",
            "--no-mcap",
            "--out",
            "run",
        ],
        dir,
    );
    assert_eq!(o.status.code(), Some(0), "{o:?}");
}

fn is_png(p: &Path) -> bool {
    std::fs::read(p).is_ok_and(|b| b.starts_with(&[0x89, b'P', b'N', b'G']))
}

fn is_svg(p: &Path) -> bool {
    std::fs::read_to_string(p)
        .is_ok_and(|s| s.starts_with("<svg") && s.trim_end().ends_with("</svg>"))
}

#[test]
fn a_run_folder_is_redrawn_whole_and_over_a_time_range() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path());
    let folder = dir.path().join("run");
    // The run's own figures, PNG and SVG.
    for f in ["trajectories", "trace"] {
        assert!(is_png(&folder.join(format!("{f}.png"))), "{f}.png");
        assert!(is_svg(&folder.join(format!("{f}.svg"))), "{f}.svg");
    }
    std::fs::remove_file(folder.join("trajectories.png")).unwrap();
    let o = vigil(&["plot", "run"], dir.path());
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("(120 of 120 ticks read drawn)"));
    assert!(is_png(&folder.join("trajectories.png")));

    // A range: its own folder, the run's figures kept, the title says the range's ticks.
    let o = vigil(&["plot", "run", "--from", "5", "--to", "8"], dir.path());
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let sub = folder.join("t5-8");
    assert!(is_png(&sub.join("trajectories.png")) && is_svg(&sub.join("trace.svg")));
    // 5.0 s ≤ t ≤ 8.0 s at dt 0.1: 31 ticks.
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("(31 of 31 ticks read drawn)"),
        "{o:?}"
    );
    let svg = std::fs::read_to_string(sub.join("trajectories.svg")).unwrap();
    assert!(
        svg.contains("31 ticks (3.1 s)"),
        "the title counts the range's ticks"
    );
}

#[test]
fn a_run_is_animated_as_a_gif() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path());
    let o = vigil(&["plot", "run", "--animate"], dir.path());
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("(120 frames of 120 drawn ticks)"));
    let gif = std::fs::read(dir.path().join("run/run.gif")).unwrap();
    assert!(gif.starts_with(b"GIF89a"));
    // One image descriptor (0x2C after a graphic control extension) per frame.
    let frames = gif
        .windows(3)
        .filter(|w| w[0] == 0x00 && w[1] == 0x2C && w[2] == 0x00)
        .count();
    assert!(frames >= 120, "{frames} frames");
}

#[test]
fn a_folder_that_cannot_be_read_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = vigil(&["plot", "nowhere"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("scenario.toml"),
        "{o:?}"
    );
    run(dir.path());
    let o = vigil(&["plot", "run", "--from", "9", "--to", "3"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("--from 9 is after --to 3"));
    // A bad value in the middle of ticks.csv: the line and the column.
    let ticks = dir.path().join("run/ticks.csv");
    let text = std::fs::read_to_string(&ticks).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut cells: Vec<String> = lines[10].split(',').map(str::to_string).collect();
    cells[3] = "north".into();
    lines[10] = cells.join(",");
    std::fs::write(&ticks, lines.join("\n") + "\n").unwrap();
    let o = vigil(&["plot", "run"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("ticks.csv: line 11: x:"), "{err}");
}

#[test]
fn a_folder_cut_short_is_drawn_up_to_its_last_whole_tick() {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path());
    // Cut ticks.csv mid-row, in tick 100 (four robots a tick, a header line).
    let ticks = dir.path().join("run/ticks.csv");
    let text = std::fs::read_to_string(&ticks).unwrap();
    let keep: Vec<&str> = text.lines().take(1 + 4 * 100 + 2).collect();
    let mut cut = keep.join("\n");
    cut.truncate(cut.len() - 7);
    std::fs::write(&ticks, cut).unwrap();
    let o = vigil(&["plot", "run"], dir.path());
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("(100 of 100 ticks read drawn)"),
        "{o:?}"
    );
}
