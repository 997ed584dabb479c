//! One verdict for both precisions: a Config of random f32 values (edge values near every
//! bound, zero, subnormals, the f32 extremes, NaN, infinities, random magnitudes) gets the same
//! answer from `Config<f32>::validate` and from the same values as `Config<f64>`, error for
//! error; and every value just past its bound is refused naming its field.

use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use planner::model::{
    bounds, CommZone, Config, ConfigError, Field, Reason, SensingZone, SpeedLimit, Standoff,
    TargetPrior, Workspace,
};
use proptest::prelude::*;

/// An f32 that is often on an edge: a bound and its neighbours, 0, ±tiny, ±huge, non-finite.
fn edgy() -> impl Strategy<Value = f32> {
    let bounds_list = [
        bounds::DT_S,
        bounds::SPEED_MPS,
        bounds::ACCEL_MPS2,
        bounds::DISTANCE_M,
        bounds::RANGE_M,
        bounds::POSITION_M,
        bounds::TARGET_SPEED_MPS,
        bounds::COV,
        bounds::COMM_DELTA,
        bounds::ETA_MPS,
        bounds::PROCESS_NOISE,
        bounds::WEIGHT,
        bounds::SENSOR_PEAK,
        bounds::SENSOR_SHAPE,
        bounds::TOLERANCE,
        0.5,
    ];
    prop_oneof![
        3 => (0..bounds_list.len(), -2i32..=2).prop_map(move |(i, ulps)| {
            let b = bounds_list[i];
            f32::from_bits((b.to_bits() as i32 + ulps) as u32)
        }),
        1 => Just(0.0f32),
        1 => Just(f32::MIN_POSITIVE / 4.0),
        1 => Just(f32::MAX),
        1 => Just(-f32::MAX),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        4 => (-20.0f32..20.0).prop_map(|e| 10f32.powf(e)),
        2 => -100.0f32..100.0,
    ]
}

fn base() -> Config<f32> {
    let mut c = Config::<f32>::new(3, 0.1, 1.0);
    c.targets
        .push(TargetPrior {
            mean: Vector4::new(1.0, 2.0, 0.1, 0.2),
            cov: Matrix4::identity() * 0.5,
        })
        .unwrap();
    c.sensing_zones
        .push(SensingZone {
            mean: Vector2::new(3.0, 0.0),
            cov: Matrix2::identity() * 0.1,
            radius: 0.5,
            eps: 0.1,
        })
        .unwrap();
    c.comm_zones
        .push(CommZone {
            mean: Vector2::new(-3.0, 0.0),
            cov: Matrix2::identity() * 0.1,
            delta: 0.5,
            eps: 0.9,
        })
        .unwrap();
    c.workspace = Some(Workspace {
        min: Vector2::new(-10.0, -10.0),
        max: Vector2::new(10.0, 10.0),
    });
    c
}

/// Slot `k` of the Config's scalars, set to `v`.
fn set(c: &mut Config<f32>, k: usize, v: f32) {
    match k {
        0 => c.dt = v,
        1 => c.limits.speed = SpeedLimit::Norm(v),
        2 => c.limits.accel = Some(v),
        3 => {
            c.limits.standoff = Some(Standoff {
                distance: v,
                eps: 0.05,
            })
        }
        4 => c.w_trace = v,
        5 => c.w_control = v,
        6 => c.process_noise = v,
        7 => c.sensor.range_peak = v,
        8 => c.sensor.bearing_shape = v,
        9 => c.comm_range = v,
        10 => c.min_separation = v,
        11 => c.solver.tolerance = Some(v),
        12 => c.targets[0].mean[k % 4] = v,
        13 => c.targets[0].mean[3] = v,
        14 => {
            c.targets[0].cov[(1, 1)] = v;
        }
        15 => {
            c.targets[0].cov[(0, 2)] = v;
            c.targets[0].cov[(2, 0)] = v;
        }
        16 => c.sensing_zones[0].radius = v,
        17 => c.sensing_zones[0].cov[(0, 0)] = v,
        18 => {
            c.sensing_zones[0].cov[(0, 1)] = v;
            c.sensing_zones[0].cov[(1, 0)] = v;
        }
        19 => c.comm_zones[0].delta = v,
        20 => c.comm_zones[0].mean.x = v,
        21 => c.comm_zones[0].cov[(1, 1)] = v,
        22 => {
            if let Some(w) = &mut c.workspace {
                w.max.x = v;
            }
        }
        23 => c.sensing_zones[0].eps = v,
        _ => c.control = planner::model::ControlCost::Norm { eta: v },
    }
}

const SLOTS: usize = 25;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    #[test]
    fn f32_and_f64_give_the_same_verdict(
        edits in proptest::collection::vec((0..SLOTS, edgy()), 1..5),
        cap in prop_oneof![Just(0u16), Just(bounds::MAX_ITERATIONS), Just(bounds::MAX_ITERATIONS + 1), any::<u16>()],
    ) {
        let mut c = base();
        for (k, v) in edits {
            set(&mut c, k, v);
        }
        c.solver.max_iterations = cap;
        let single = c.validate();
        let double = c.cast::<f64>().validate();
        prop_assert_eq!(single, double, "{:?}", c);
    }
}

#[test]
fn a_value_just_past_its_bound_is_refused_naming_its_field() {
    let next = |b: f32| f32::from_bits(b.to_bits() + 1);
    let cases: [(usize, f32, Field); 10] = [
        (0, bounds::DT_S, Field::Dt),
        (1, bounds::SPEED_MPS, Field::Speed),
        (2, bounds::ACCEL_MPS2, Field::Accel),
        (3, bounds::DISTANCE_M, Field::Standoff),
        (4, bounds::WEIGHT, Field::WTrace),
        (6, bounds::PROCESS_NOISE, Field::ProcessNoise),
        (9, bounds::RANGE_M, Field::CommRange),
        (16, bounds::DISTANCE_M, Field::SensingRadius(0)),
        (19, bounds::COMM_DELTA, Field::CommDelta(0)),
        (20, bounds::POSITION_M, Field::CommMean(0)),
    ];
    for (k, b, field) in cases {
        let mut at = base();
        set(&mut at, k, b);
        assert_eq!(at.validate(), Ok(()), "{field} at its bound {b}");
        assert_eq!(
            at.cast::<f64>().validate(),
            Ok(()),
            "{field} at its bound {b}"
        );
        let mut past = base();
        set(&mut past, k, next(b));
        let e = Err(ConfigError::new(field, Reason::TooLarge));
        assert_eq!(past.validate(), e, "{field} past its bound");
        assert_eq!(past.cast::<f64>().validate(), e, "{field} past its bound");
        assert_eq!(
            f64::from(field.upper_bound()).to_bits(),
            f64::from(b).to_bits()
        );
    }
    let mut c = base();
    c.solver.max_iterations = bounds::MAX_ITERATIONS + 1;
    let err = c.validate().unwrap_err();
    assert_eq!(
        err,
        ConfigError::new(Field::SolverMaxIterations, Reason::TooLarge)
    );
    assert_eq!(err.to_string(), "solver.max_iterations: too large");
    c.solver.max_iterations = bounds::MAX_ITERATIONS;
    assert_eq!(c.validate(), Ok(()));
}

/// The issue's examples: dt and u_max of 3.4e38 were accepted, and a target variance of 3.4e38
/// was accepted by one precision and refused by the other.
#[test]
fn the_issues_examples_are_refused_by_both() {
    for (k, field) in [(0, Field::Dt), (1, Field::Speed), (14, Field::TargetCov(0))] {
        let mut c = base();
        set(&mut c, k, 3.4e38);
        let e = Err(ConfigError::new(field, Reason::TooLarge));
        assert_eq!(c.validate(), e);
        assert_eq!(c.cast::<f64>().validate(), e);
    }
}
