//! The planner's tick: input checks, sequencing, bounded commands, and tracking over a run.

use nalgebra::Vector2;
use planner::tick::{MeasurementInput, Planner, RobotInput, TickError, TickInput, TickStatus};
use vigil_test_support::scenario::{mission, record, Size};

fn input(seq: u32, time: f64, positions: &[Vector2<f64>]) -> TickInput<f64> {
    TickInput {
        seq,
        time,
        robots: positions
            .iter()
            .map(|p| RobotInput {
                position: *p,
                velocity: Vector2::zeros(),
                sensor_ok: true,
                link_ok: true,
            })
            .collect(),
        measurements: Default::default(),
    }
}

#[test]
fn stale_and_duplicate_sequence_numbers_are_refused() {
    let (cfg, robots, _) = mission(Size(2, 1, 0, 0), 1);
    let mut p = Planner::new(cfg).unwrap();
    p.tick(&input(5, 0.0, &robots)).unwrap();
    assert_eq!(
        p.tick(&input(5, 0.1, &robots)),
        Err(TickError::Stale { seq: 5, last: 5 })
    );
    assert_eq!(
        p.tick(&input(3, 0.2, &robots)),
        Err(TickError::Stale { seq: 3, last: 5 })
    );
    assert!(p.tick(&input(6, 0.1, &robots)).is_ok());
    assert_eq!(p.stats().stale_inputs, 2);
}

/// SPEC §3: the sequence number wraps. After 0xFFFFFFFF the ticks 0, 1, 2 are served; a number
/// half the counter behind is stale, and so is the last one again.
#[test]
fn the_sequence_number_wraps_around() {
    let (cfg, robots, _) = mission(Size(2, 1, 0, 0), 1);
    let mut p = Planner::new(cfg).unwrap();
    p.tick(&input(u32::MAX - 1, 0.0, &robots)).unwrap();
    p.tick(&input(u32::MAX, 0.1, &robots)).unwrap();
    for (k, seq) in [0u32, 1, 2].into_iter().enumerate() {
        let t = 0.2 + 0.1 * k as f64;
        assert!(p.tick(&input(seq, t, &robots)).is_ok(), "seq {seq}");
    }
    assert_eq!(
        p.tick(&input(2, 0.6, &robots)),
        Err(TickError::Stale { seq: 2, last: 2 })
    );
    let behind = 2u32.wrapping_sub(1 << 31);
    assert_eq!(
        p.tick(&input(behind, 0.7, &robots)),
        Err(TickError::Stale {
            seq: behind,
            last: 2
        })
    );
    assert!(p.tick(&input(3, 0.8, &robots)).is_ok());
}

#[test]
fn serial_number_comparison_follows_rfc_1982() {
    use planner::tick::seq_is_newer;
    assert!(seq_is_newer(1, 0));
    assert!(seq_is_newer(0, u32::MAX));
    assert!(seq_is_newer((1 << 31) - 1, 0));
    assert!(!seq_is_newer(1 << 31, 0), "exactly half way is not newer");
    assert!(!seq_is_newer(0, 0));
    assert!(!seq_is_newer(u32::MAX, 0));
}

#[test]
fn non_finite_entries_are_rejected_counted_and_never_reach_the_solver() {
    let (cfg, robots, _) = mission(Size(2, 1, 0, 0), 1);
    let mut p = Planner::new(cfg).unwrap();
    // A first tick without a valid position for robot 1 cannot be planned.
    let mut first = input(1, 0.0, &robots);
    first.robots[1].position.x = f64::NAN;
    assert_eq!(p.tick(&first), Err(TickError::NoPosition { robot: 1 }));
    p.tick(&input(2, 0.0, &robots)).unwrap();
    let before = p.filters()[0];
    // Now a NaN position (replaced by the last known one) and three bad measurements: NaN
    // range, infinite bearing, unknown target; one from a robot whose sensor is reported broken.
    let mut t = input(3, 0.1, &robots);
    t.robots[0].position.y = f64::INFINITY;
    t.robots[1].sensor_ok = false;
    for m in [
        MeasurementInput {
            robot: 0,
            target: 0,
            range: f64::NAN,
            bearing: 0.0,
        },
        MeasurementInput {
            robot: 0,
            target: 0,
            range: 1.0,
            bearing: f64::INFINITY,
        },
        MeasurementInput {
            robot: 0,
            target: 7,
            range: 1.0,
            bearing: 0.0,
        },
        MeasurementInput {
            robot: 1,
            target: 0,
            range: 1.0,
            bearing: 0.0,
        },
    ] {
        t.measurements.push(m).unwrap();
    }
    let out = p.tick(&t).unwrap();
    assert_eq!(out.rejected_entries, 5);
    assert_eq!(p.stats().rejected_entries, 5);
    assert!(matches!(out.status, TickStatus::Planned(_)));
    for c in &out.commands {
        assert!(c.iter().all(|v| v.is_finite() && v.abs() <= 1.0));
    }
    // No measurement was applied: the filter only predicted (its covariance grew).
    assert!(p.filters()[0].position_trace() > before.position_trace());
    assert!(p.filters()[0].mean.iter().all(|v| v.is_finite()));
}

#[test]
fn time_must_advance_and_robot_count_must_match() {
    let (cfg, robots, _) = mission(Size(2, 1, 0, 0), 1);
    let mut p = Planner::new(cfg).unwrap();
    p.tick(&input(1, 1.0, &robots)).unwrap();
    assert_eq!(p.tick(&input(2, 1.0, &robots)), Err(TickError::Time));
    assert_eq!(p.tick(&input(3, f64::NAN, &robots)), Err(TickError::Time));
    assert_eq!(
        p.tick(&input(4, 2.0, &robots[..1])),
        Err(TickError::RobotCount {
            got: 1,
            expected: 2
        })
    );
}

/// Over a closed-loop run every command is finite and within its bound, every zone report is
/// finite, and the tracking uncertainty drops far below the prior's.
#[test]
fn a_closed_loop_run_tracks_the_targets_with_bounded_commands() {
    let (cfg, inputs) = record(Size(4, 2, 1, 1), 3, 150);
    let u_max = cfg.limits.speed.per_axis();
    let prior: f64 = cfg
        .targets
        .iter()
        .map(|t| t.cov[(0, 0)] + t.cov[(1, 1)])
        .sum();
    let mut p = Planner::new(cfg).unwrap();
    let mut last = 0.0;
    for i in &inputs {
        let out = p.tick(i).unwrap();
        for c in &out.commands {
            assert!(c.iter().all(|v| v.is_finite() && v.abs() <= u_max));
        }
        for row in &p.zone_reports() {
            assert!(row
                .iter()
                .all(|z| z.margin.is_finite() && (0.0..=1.0).contains(&z.probability_bound)));
        }
        last = out.traces.iter().sum();
    }
    assert!(last < prior / 20.0, "trace {last} vs prior {prior}");
}

/// The server's placeholder (`Planner::placeholder`, built without `Planner::new`'s set-up)
/// is the planner of `Config::new(1, 1, 1)`, and a Config swapped into it plans as a planner
/// built from that Config does.
#[test]
fn the_placeholder_is_the_trivial_configs_planner_and_reconfigures_like_a_new_one() {
    let trivial = planner::model::Config::<f64>::new(1, 1.0, 1.0);
    assert!(trivial.validate().is_ok());
    let mut p = Planner::<f64>::placeholder();
    assert_eq!(p.config(), &trivial);
    assert!(p.filters().is_empty());
    let (cfg, robots, _) = mission(Size(3, 2, 1, 1), 7);
    let mut fresh = Planner::new(cfg.clone()).unwrap();
    let mut swapped = cfg.clone();
    p.reconfigure_from(&mut swapped).unwrap();
    assert_eq!(p.config(), &cfg);
    assert_eq!(p.filters(), fresh.filters());
    for k in 0..5u32 {
        let i = input(k + 1, f64::from(k) * 0.1, &robots);
        assert_eq!(p.tick(&i), fresh.tick(&i), "tick {k}");
    }
}
