//! The flyable default moves like a robot (issue #12, "Done when"): on fig3 and fig2, its turns
//! over 90° (between consecutive ticks moving above 1 mm/s) are at most 2 % of the moving pairs,
//! mean over the seeds' runs; the planner's commands keep the acceleration bound on every tick
//! they were applied; the robots stay at least d_s from every true target on ≥ 95 % of
//! robot-ticks and never within d_s/2. Without the smoothing terms (`w_smooth = 0`,
//! `w_reverse = 0`) the same seeds turn back far more often, which is what the terms are for
//! (planner::problem, "The smoothing terms").
//!
//! Five seeds (0–4); docs/EXPERIMENTS.md, "Robot limits", has the 200-seed sweeps (fig3 1.56 %,
//! fig2 0.75 %; without the terms 11.0 % and 7.3 %).

use hil_sim::report::metrics::run_inproc;
use hil_sim::report::motion::{MotionLimits, MotionSummary};
use hil_sim::scenario::Scenario;
use hil_sim::session::RunOptions;

/// The built-in scenario `name`, with `prefix` written before its first line.
fn scenario(name: &str, prefix: &str) -> Scenario {
    let text = Scenario::builtin_text(name).expect("built-in");
    Scenario::from_toml(&format!("{prefix}{text}")).expect("valid")
}

/// The motion summaries of seeds 0–4.
fn runs(s: &Scenario) -> Vec<MotionSummary> {
    let limits = MotionLimits::of(s);
    (0..5)
        .map(|seed| {
            let mut opts = RunOptions::for_scenario(s);
            opts.seed = seed;
            let log =
                run_inproc(s, &opts).unwrap_or_else(|e| panic!("{} seed {seed}: {e}", s.name));
            MotionSummary::of(&log, &limits)
        })
        .collect()
}

fn mean_turns(runs: &[MotionSummary]) -> f64 {
    runs.iter().map(|m| m.turns_over_90_share).sum::<f64>() / runs.len() as f64
}

fn assert_flies(name: &str) {
    let default = runs(&scenario(name, ""));
    let turns = mean_turns(&default);
    assert!(
        turns <= 0.02,
        "{name}: turns over 90° {:.2} %",
        100.0 * turns
    );
    for (seed, m) in default.iter().enumerate() {
        let within = m.accel_within_limit_share.expect("an acceleration bound");
        assert!(within >= 1.0, "{name} seed {seed}: {within} within a_max");
        let beyond = m.share_beyond_standoff.expect("a standoff");
        assert!(beyond >= 0.95, "{name} seed {seed}: {beyond} beyond d_s");
        let below = m.share_below_half_standoff.expect("a standoff");
        assert!(below <= 0.0, "{name} seed {seed}: {below} within d_s/2");
    }
    let unsmoothed = runs(&scenario(name, "w_smooth = 0.0\nw_reverse = 0.0\n"));
    let before = mean_turns(&unsmoothed);
    assert!(
        before > 0.05,
        "{name}: without the smoothing terms {:.2} %",
        100.0 * before
    );
}

#[test]
fn fig3_flyable_default_turns_back_on_at_most_2_percent_of_moving_pairs() {
    assert_flies("fig3");
}

#[test]
fn fig2_flyable_default_turns_back_on_at_most_2_percent_of_moving_pairs() {
    assert_flies("fig2");
}
