//! Memory stays flat whatever the number of ticks (issue #16): the peak resident memory of a
//! `vigil sil --link inproc` run ten times longer is within 1.3× of the shorter run's.
//!
//! The peak is the child's `ru_maxrss` (getrusage of the waited-for children): deterministic
//! enough, not timed. Its own test binary, one test, so no other test's children count. The
//! default is random-walk (its planner is fast) for 5 000 and 50 000 ticks: both runs past the
//! figures' cap of 4096 ticks and the motion percentiles' 8192 exact samples, about 20 s with
//! the test profile; `VIGIL_SOAK=1` runs fig3 for 20 000 and 200 000 ticks.

use std::process::Command;

/// The largest peak RSS of the children waited for so far (KiB).
fn children_max_rss_kib() -> i64 {
    // SAFETY: getrusage fills the zeroed struct we pass it.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    assert_eq!(
        unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &raw mut u) },
        0
    );
    u.ru_maxrss
}

fn run(scenario: &str, ticks: u32, dir: &std::path::Path) -> i64 {
    let out = dir.join(format!("run-{ticks}"));
    let o = Command::new(env!("CARGO_BIN_EXE_vigil"))
        .args(["sil", "--link", "inproc", "--scenario", scenario])
        .args(["--ticks", &ticks.to_string(), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    children_max_rss_kib()
}

#[test]
fn peak_memory_does_not_grow_with_the_ticks() {
    let soak = std::env::var_os("VIGIL_SOAK").is_some();
    let (scenario, short, long) = if soak {
        ("fig3", 20_000, 200_000)
    } else {
        ("random-walk", 5_000, 50_000)
    };
    let dir = tempfile::tempdir().unwrap();
    // The shorter run first: the children's maximum is then the shorter run's, and after the
    // longer one the larger of the two.
    let a = run(scenario, short, dir.path());
    let b = run(scenario, long, dir.path());
    eprintln!("peak RSS ({scenario}): {short} ticks {a} KiB, {long} ticks {b} KiB");
    assert!(
        b * 10 < a * 13,
        "peak RSS grew from {a} KiB ({short} ticks) to {b} KiB ({long} ticks)"
    );
}
