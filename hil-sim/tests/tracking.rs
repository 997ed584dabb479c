//! The estimate is consistent in closed loop (issue #12, item 5): on fig2 and fig3, in the
//! flyable formulation (the default) and in the paper's, the planner's estimate has a mean
//! squared error within 0.5–2× its mean trace and at most 2 % of target-ticks beyond the 99 %
//! NEES bound (e² > 9.21·trace), counted from tick 20 and pooled over the seeds.
//!
//! Before the iterated update (firmware/planner/src/ekf.rs) the paper formulation gave 5.3×
//! and 22 % on fig3, 7.0× and 22 % on fig2 (20 seeds). Five seeds by default; `VIGIL_SOAK=1`
//! runs 200, as docs/EXPERIMENTS.md reports.

use hil_sim::report::metrics::run_inproc;
use hil_sim::report::output::TrackingSummary;
use hil_sim::scenario::Scenario;
use hil_sim::session::RunOptions;

fn seeds() -> std::ops::Range<u64> {
    if std::env::var_os("VIGIL_SOAK").is_some() {
        0..200
    } else {
        0..5
    }
}

/// The built-in scenario `name`, in the paper formulation when `paper`.
fn scenario(name: &str, paper: bool) -> Scenario {
    let text = Scenario::builtin_text(name).expect("built-in");
    let text = if paper {
        format!("formulation = \"paper\"\n{text}")
    } else {
        text.to_string()
    };
    Scenario::from_toml(&text).expect("valid")
}

/// (MSE / mean trace, share beyond the 99 % bound), pooled over the seeds' target-ticks.
fn pooled_consistency(s: &Scenario) -> (f64, f64) {
    let (mut n, mut e2, mut trace, mut beyond) = (0.0, 0.0, 0.0, 0.0);
    for seed in seeds() {
        let mut opts = RunOptions::for_scenario(s);
        opts.seed = seed;
        let log = run_inproc(s, &opts).unwrap_or_else(|e| panic!("{} seed {seed}: {e}", s.name));
        let t = TrackingSummary::of(&log);
        let k = f64::from(t.target_ticks);
        let mse = t.rmse_m * t.rmse_m;
        n += k;
        e2 += mse * k;
        trace += mse / t.mse_over_trace * k;
        beyond += t.share_beyond_99 * k;
    }
    (e2 / trace, beyond / n)
}

fn assert_consistent(name: &str, paper: bool) {
    let s = scenario(name, paper);
    let (ratio, beyond) = pooled_consistency(&s);
    let label = if paper { "paper" } else { "flyable" };
    assert!(
        (0.5..=2.0).contains(&ratio),
        "{name} ({label}): MSE / trace = {ratio:.3}"
    );
    assert!(
        beyond <= 0.02,
        "{name} ({label}): {:.2} % of target-ticks beyond the 99 % bound",
        beyond * 100.0
    );
}

#[test]
fn fig3_estimate_is_consistent_in_both_formulations() {
    assert_consistent("fig3", false);
    assert_consistent("fig3", true);
}

#[test]
fn fig2_estimate_is_consistent_in_both_formulations() {
    assert_consistent("fig2", false);
    assert_consistent("fig2", true);
}
