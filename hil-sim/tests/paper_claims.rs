//! The paper's claims, checked on the built-in experiments and scenarios (issue #6). Every run
//! is in-process (f64 planner, every frame through the protocol) and deterministic per seed.
//!
//! - Fig. 2: a larger Σ and a smaller ε₁ each keep the robots farther from the sensing zone.
//! - Fig. 3: a larger Σ and a larger ε₂ each keep a larger gap to the jammer's disc; the four
//!   robots split into two pairs, one per target.
//! - The guarantee: the exact risk (quadrature) is ≤ ε₁ and ≤ 1 − ε₂ at every Solved tick, and
//!   the standoff's ≤ ε_s.
//! - The baselines (sweep over 200 seeds): risk-aware is attacked less than risk-neutral, and
//!   tracks better than worst-case.
//!
//! By default every claim runs on a short set of seeds (4 per experiment, 20 per sweep);
//! `VIGIL_SOAK=1` runs the long version: 20 seeds per experiment and the 200-seed sweeps that
//! docs/EXPERIMENTS.md reports.

use hil_sim::report::metrics::run_inproc;
use hil_sim::report::output::Summary;
use hil_sim::risk::baseline::PlannerKind;
use hil_sim::scenario::{Scenario, BUILTIN};
use hil_sim::session::RunOptions;
use hil_sim::study::experiment::{Experiment, RowRun};
use hil_sim::study::sweep::sweep;

fn soak() -> bool {
    std::env::var_os("VIGIL_SOAK").is_some()
}

/// The seeds of the experiment claims.
fn seeds() -> std::ops::Range<u64> {
    if soak() {
        0..20
    } else {
        0..4
    }
}

/// The seeds of a sweep claim: 200 from 0 under `VIGIL_SOAK`, else 20 from `short_from`.
fn sweep_seeds(short_from: u64) -> (u64, usize) {
    if soak() {
        (0, 200)
    } else {
        (short_from, 20)
    }
}

fn rows(name: &str, seed: u64) -> Vec<RowRun> {
    Experiment::builtin(name)
        .expect("built-in")
        .expect("valid")
        .run(PlannerKind::RiskAware, Some(seed))
        .expect("every row runs")
}

#[test]
fn fig2_a_larger_sigma_and_a_smaller_eps_each_keep_a_larger_clearance() {
    for seed in seeds() {
        let r = rows("fig2", seed);
        let (base, sigma, eps) = (&r[0].metrics, &r[1].metrics, &r[2].metrics);
        for (row, m) in [("Σ = 0.2", sigma), ("ε₁ = 0.002", eps)] {
            assert!(
                m.min_distance_to_zone_mean_m > base.min_distance_to_zone_mean_m + 0.05,
                "seed {seed}, {row}: min distance to μ {:.3} vs row 1 {:.3}",
                m.min_distance_to_zone_mean_m,
                base.min_distance_to_zone_mean_m
            );
            assert!(
                m.min_gap_to_zone_disc_m > base.min_gap_to_zone_disc_m + 0.05,
                "seed {seed}, {row}: gap {:.3} vs row 1 {:.3}",
                m.min_gap_to_zone_disc_m,
                base.min_gap_to_zone_disc_m
            );
        }
    }
}

/// Fig. 3's "distance from the jammer" is the gap of eq. 13, ‖x − μ‖ − δ₂·c*: a robot is
/// safe when its distance to the jammer is large relative to its link length. A larger Σ also
/// raises the plain distance to μ. A larger ε₂ does not, on these seeds: the robots meet the
/// stricter gap partly by shortening their links (c*), which shrinks the jamming disc. The
/// table in docs/EXPERIMENTS.md shows both.
#[test]
fn fig3_a_larger_sigma_and_a_larger_eps_each_keep_a_larger_gap_to_the_jammer() {
    for seed in seeds() {
        let r = rows("fig3", seed);
        let (base, sigma, eps) = (&r[0].metrics, &r[1].metrics, &r[2].metrics);
        for (row, m) in [("Σ = 0.2", sigma), ("ε₂ = 0.999", eps)] {
            assert!(
                m.min_gap_to_zone_disc_m > base.min_gap_to_zone_disc_m + 0.05,
                "seed {seed}, {row}: gap {:.3} vs row 1 {:.3}",
                m.min_gap_to_zone_disc_m,
                base.min_gap_to_zone_disc_m
            );
        }
        assert!(
            sigma.min_distance_to_zone_mean_m > base.min_distance_to_zone_mean_m,
            "seed {seed}: Σ = 0.2 min distance to μ {:.3} vs row 1 {:.3}",
            sigma.min_distance_to_zone_mean_m,
            base.min_distance_to_zone_mean_m
        );
        assert!(
            sigma.mean_distance_to_zone_mean_m > base.mean_distance_to_zone_mean_m,
            "seed {seed}: Σ = 0.2 mean distance to μ"
        );
    }
}

#[test]
fn fig3_the_robots_split_into_two_pairs_one_per_target() {
    for seed in seeds() {
        for row in rows("fig3", seed) {
            let m = &row.metrics;
            assert!(
                m.even_split_last_half >= 0.95,
                "seed {seed}, {}: an even split on only {:.2} of the last half's ticks",
                row.label,
                m.even_split_last_half
            );
            // And each pair stays with its target: the robots nearest each target at the end
            // are the ones nearest it at the middle of the run.
            let nearest = |t: &hil_sim::session::TickRecord| -> Vec<usize> {
                t.robots
                    .iter()
                    .map(|r| {
                        (0..t.targets.len())
                            .min_by(|&a, &b| {
                                let d = |j: usize| (t.targets[j].truth - r.position).norm();
                                d(a).total_cmp(&d(b))
                            })
                            .unwrap()
                    })
                    .collect()
            };
            let ticks = &row.log.ticks;
            let (mid, end) = (&ticks[ticks.len() / 2], &ticks[ticks.len() - 1]);
            assert_eq!(
                nearest(mid),
                nearest(end),
                "seed {seed}, {}: the pairs changed",
                row.label
            );
        }
    }
}

/// Every built-in scenario and every experiment row, with the risk-aware planner.
#[test]
fn the_exact_risk_is_within_the_bound_at_every_solved_tick_of_every_builtin_scenario() {
    let mut scenarios: Vec<Scenario> = BUILTIN
        .iter()
        .map(|(name, text)| Scenario::from_toml(text).unwrap_or_else(|e| panic!("{name}: {e}")))
        .collect();
    for (name, _) in hil_sim::study::experiment::BUILTIN_EXPERIMENTS {
        let e = Experiment::builtin(name).unwrap().unwrap();
        scenarios.extend(e.rows.into_iter().map(|r| r.scenario));
    }
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for s in &scenarios {
        // The risk-aware planner, RunOptions' default.
        let opts = RunOptions::for_scenario(s);
        let log = run_inproc(s, &opts).unwrap_or_else(|e| panic!("{}: {e}", s.name));
        let summary = Summary::of(&log, s);
        // The standoff's exact risk (P(‖y − x_target‖ ≤ d_s) under the filter's prediction) is
        // reported exactly when the scenario has a standoff, and checked as the zones' is.
        assert_eq!(
            summary.exact_risk.standoff.is_some(),
            s.mission.limits().standoff.is_some(),
            "{}",
            s.name
        );
        let zones = summary
            .exact_risk
            .sensing
            .iter()
            .chain(&summary.exact_risk.comm)
            .chain(&summary.exact_risk.standoff);
        for (k, z) in zones.enumerate() {
            assert!(
                z.max_solved <= z.bound,
                "{}, zone {k}: exact risk {:.6} > bound {}",
                s.name,
                z.max_solved,
                z.bound
            );
            worst = worst.max(z.max_solved / z.bound);
            checked += 1;
        }
        let status = |k: &str| summary.solver.status.get(k).copied().unwrap_or(0) as usize;
        // With a standoff, a Solved answer that misses the standoff's own bound (its recovery
        // floor active) is reported Infeasible: the solver converged, to the recovery path.
        // Those ticks keep the robots off the true targets (the motion figures), not eq. 11's
        // bound on the estimate.
        let recovering = if s.mission.limits().standoff.is_some() {
            status("infeasible")
        } else {
            0
        };
        let converged = status("solved") + recovering;
        assert!(
            converged * 10 >= log.ticks.len() * 9,
            "{}: only {} ticks solved ({recovering} more in the standoff's recovery)",
            s.name,
            status("solved")
        );
        if let Some(share) = summary.motion.share_beyond_standoff {
            assert!(
                share >= 0.95,
                "{}: only {share} of robot-ticks beyond the standoff",
                s.name
            );
        }
    }
    println!("{checked} zone runs, worst exact risk / bound {worst:.3}");
    // The bound is approached, not met with room to spare everywhere: some zone is active.
    assert!(worst > 0.5, "no active zone constraint anywhere: {worst}");
}

/// 200 seeds of `fig2-aniso` per planner (20 without `VIGIL_SOAK`), paired: the sweep's claims
/// hold with their 95 % intervals clear of zero. On the isotropic fig2, worst-case with k = 3 is the same
/// constraint as risk-aware with ε₁ = 0.00135, so the comparison is one of ε; fig2-aniso's
/// zone is uncertain along one axis, where a worst case over every direction costs most.
/// docs/EXPERIMENTS.md has both sweeps.
#[test]
fn sweep_risk_aware_is_attacked_less_than_risk_neutral_and_tracks_better_than_worst_case() {
    let s = Scenario::builtin("fig2-aniso").unwrap().unwrap();
    let (first, runs) = sweep_seeds(0);
    let r = sweep(&s, &PlannerKind::ALL, first, runs, None, &|| {});
    let v = |p: PlannerKind| r.variants.iter().find(|v| v.planner == p).unwrap();
    let (aware, neutral, worst) = (
        v(PlannerKind::RiskAware),
        v(PlannerKind::RiskNeutral),
        v(PlannerKind::WorstCase),
    );
    for x in [aware, neutral, worst] {
        assert_eq!((x.runs, x.failed), (runs, 0), "{}", x.planner);
    }
    println!("{}", r.markdown());
    let d = neutral.in_zone_fraction_minus_risk_aware.unwrap();
    assert!(
        d.low() > 0.0,
        "risk-neutral − risk-aware in-zone fraction: {:.4} ± {:.4}",
        d.mean,
        d.half_width
    );
    let d = worst.mean_trace_minus_risk_aware.unwrap();
    assert!(
        d.low() > 0.0,
        "worst-case − risk-aware mean trace: {:.5} ± {:.5}",
        d.mean,
        d.half_width
    );
    assert!(aware.in_zone_fraction.mean < neutral.in_zone_fraction.mean);
    assert!(aware.mean_trace.mean < worst.mean_trace.mean);
    // And the guarantee holds on every seed.
    assert!(
        aware.max_risk_over_bound_solved <= 1.0,
        "{}",
        aware.max_risk_over_bound_solved
    );
}

/// The jammer's guarantee over 200 seeds of fig3 (without `VIGIL_SOAK`, the 20 seeds from 50),
/// where robots sit near the edge of each other's comm range: c* (eq. 6) jumps when a
/// neighbour enters the range, so the exact risk must be computed with the neighbours the
/// planner saw. Seed 59 caught a version that decided neighbours on the true positions:
/// 0.89 > 1 − ε₂ = 0.01 at a Solved tick; the short run includes it.
#[test]
fn fig3_the_jamming_risk_is_within_the_bound_at_every_solved_tick_over_many_seeds() {
    let s = Scenario::builtin("fig3").unwrap().unwrap();
    let (first, runs) = sweep_seeds(50);
    let r = sweep(&s, &[PlannerKind::RiskAware], first, runs, None, &|| {});
    let v = &r.variants[0];
    assert_eq!((v.runs, v.failed), (runs, 0));
    assert!(
        v.max_risk_over_bound_solved <= 1.0,
        "exact risk / bound {}",
        v.max_risk_over_bound_solved
    );
}
