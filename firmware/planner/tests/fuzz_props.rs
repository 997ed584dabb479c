//! Proptest equivalents of the planner's fuzz targets `config` and `tick_input`
//! (firmware/planner/fuzz, docs/FUZZING.md), in the default test suite.
//!
//! The properties are not restated here: this file calls the fuzz targets' own
//! `vigil_test_support::planner_fuzz::{check_config, check_tick_input}` on bytes that proptest
//! builds: wire Configs with fields set to edge values (NaN, ±∞, 0, ε at its bounds, 10²⁰, …)
//! and sometimes a corrupted byte; TickInput sequences with duplicate, stale and wrapped
//! sequence numbers, wrong robot counts, unknown targets, times that stand still, and
//! non-finite entries. It also checks that the seed corpus in `fuzz/seeds/` is the one
//! [`seeds`] generates (`VIGIL_WRITE_SEEDS=1` rewrites it) and runs every file there, seeds
//! and regression inputs alike, through its target's check.
#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: counts and indices below the capacities"
)]

use proptest::prelude::*;
use proptest::sample::select;
use protocol::{Bearing, Measurement, RobotInput, TickInput, MAX_TARGETS};
use vigil_test_support::planner_fuzz as props;
use vigil_test_support::seeds::check_seed_corpora;

use props::{config_bytes, preset, preset_tick, tick_record, PRESETS};

// ---- seeds ----------------------------------------------------------------------------------

/// A Config at every capacity: 16 robots, 8 targets, 8 + 8 zones (two chunks on the wire).
fn full_config() -> protocol::Config {
    let mut c = preset(2);
    c.n_robots = protocol::MAX_ROBOTS as u8;
    let (t, s, z) = (c.targets[0], c.sensing_zones[0], c.comm_zones[0]);
    c.targets.clear();
    c.sensing_zones.clear();
    c.comm_zones.clear();
    for i in 0..8 {
        let k = i as f32;
        let _ = c.targets.push(protocol::TargetPrior {
            mean: [k, -k, 0.1, 0.0],
            ..t
        });
        let _ = c.sensing_zones.push(protocol::SensingZone {
            mean: [3.3 * k, 1.0],
            ..s
        });
        let _ = c.comm_zones.push(protocol::CommZone {
            mean: [-2.7 * k, 4.0],
            ..z
        });
    }
    c
}

/// The generated seed corpus: (target, file name, bytes).
fn seeds() -> Vec<(&'static str, String, Vec<u8>)> {
    let mut out = Vec::new();
    for p in 0..PRESETS {
        out.push(("config", format!("preset-{p}"), config_bytes(&preset(p))));
    }
    out.push(("config", "full".into(), config_bytes(&full_config())));
    for p in 0..PRESETS {
        let n = preset(p).n_robots;
        for (f, scalar) in [(0u8, "f32"), (1, "f64")] {
            let mut bytes = vec![(p << 1) | f];
            // Seq 1, 2; a duplicate of 2; 1 again (stale); 5; then 6, 7, 8 with a robot's x, a
            // measurement's range and the time made NaN in the twin's copy.
            let records = [
                (0, 0, 1),
                (0, 0, 2),
                (1, 0, 3),
                (2, 0, 4),
                (3 << 2, 0, 5),
                (0, 0x80, 6),
                (0, 0x80 | n, 7),
                (0, 0xE0, 8),
            ];
            for (op, poison, k) in records {
                bytes.extend(tick_record(op, poison, &preset_tick(p, k)));
            }
            out.push(("tick_input", format!("preset-{p}-{scalar}"), bytes));
        }
    }
    out
}

#[test]
fn fuzz_seeds_are_current_and_every_seed_upholds_its_property() {
    check_seed_corpora(
        env!("CARGO_MANIFEST_DIR"),
        seeds(),
        &[
            ("config", props::check_config),
            ("tick_input", props::check_tick_input),
        ],
        "planner",
    );
}

// ---- strategies -----------------------------------------------------------------------------

/// Edge values first, then anything.
fn edge_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        3 => select(vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -0.0,
            -1.0,
            1e-45,
            1e-30,
            1e-8,
            0.5,
            0.49999997,
            0.50000006,
            1.0,
            0.99999994,
            1e20,
            3e38,
            f32::MAX,
        ]),
        2 => -10.0f32..10.0,
        1 => any::<f32>(),
    ]
}

/// Sets scalar `field` (of list entry `entry`, for the lists) of a wire Config to `v`.
fn set_field(c: &mut protocol::Config, field: u8, entry: u8, v: f32) {
    let e = usize::from(entry);
    match field {
        0 => c.dt_s = v,
        1 => match &mut c.limits.speed {
            protocol::SpeedLimit::Box { u_max_mps: m }
            | protocol::SpeedLimit::Norm { v_max_mps: m } => *m = v,
        },
        2..=5 => c.workspace.get_or_insert([-20.0, -20.0, 20.0, 20.0])[usize::from(field - 2)] = v,
        6 => c.w_trace = v,
        7 => c.w_control = v,
        8 => c.control = protocol::ControlCost::Norm { eta: v },
        9 => c.sensor.range_peak = v,
        10 => c.sensor.range_shape = v,
        11 => c.sensor.bearing_peak = v,
        12 => c.sensor.bearing_shape = v,
        13 => c.process_noise = v,
        14 => c.comm_range_m = v,
        15 => c.min_separation_m = v,
        16 => c.solver.tolerance = Some(v),
        17..=30 => {
            let n = c.targets.len();
            if let Some(t) = c.targets.get_mut(e % n.max(1)) {
                let k = usize::from(field - 17);
                if k < 4 {
                    t.mean[k] = v;
                } else {
                    t.cov[k - 4] = v;
                }
            }
        }
        31..=37 => {
            let n = c.sensing_zones.len();
            if let Some(z) = c.sensing_zones.get_mut(e % n.max(1)) {
                match field - 31 {
                    k @ 0..=1 => z.mean[usize::from(k)] = v,
                    k @ 2..=4 => z.cov[usize::from(k - 2)] = v,
                    5 => z.radius_m = v,
                    _ => z.eps = v,
                }
            }
        }
        38..=44 => {
            let n = c.comm_zones.len();
            if let Some(z) = c.comm_zones.get_mut(e % n.max(1)) {
                match field - 38 {
                    k @ 0..=1 => z.mean[usize::from(k)] = v,
                    k @ 2..=4 => z.cov[usize::from(k - 2)] = v,
                    5 => z.delta = v,
                    _ => z.eps = v,
                }
            }
        }
        45 => c.limits.accel_mps2 = Some(v),
        46 => {
            c.limits
                .standoff
                .get_or_insert(protocol::Standoff {
                    distance_m: 0.5,
                    eps: 0.05,
                })
                .distance_m = v
        }
        _ => {
            c.limits
                .standoff
                .get_or_insert(protocol::Standoff {
                    distance_m: 0.5,
                    eps: 0.05,
                })
                .eps = v
        }
    }
}

/// A wire Config, a preset or the full one, with up to four scalars set to edge values, its
/// counts and lists reshaped, and sometimes one byte of its transfer corrupted.
fn arb_config_bytes() -> impl Strategy<Value = Vec<u8>> {
    (
        0..=PRESETS,
        proptest::collection::vec((0u8..48, any::<u8>(), edge_f32()), 0..4),
        prop_oneof![
            4 => Just(None),
            1 => Just(Some(0u8)),
            2 => (1u8..=16).prop_map(Some),
            1 => (17u8..=255).prop_map(Some),
        ],
        prop_oneof![
            3 => Just(None),
            1 => Just(Some(0u16)),
            2 => (1u16..=100).prop_map(Some),
            1 => any::<u16>().prop_map(Some),
        ],
        (
            any::<bool>(),
            any::<bool>(),
            0usize..=8,
            0usize..=8,
            0usize..=8,
        ),
        prop_oneof![6 => Just(None), 1 => any::<(usize, u8)>().prop_map(Some)],
    )
        .prop_map(
            |(p, sets, robots, iterations, (flip_control, flip_ws, nt, ns, nc), corrupt)| {
                let mut c = if p == PRESETS {
                    full_config()
                } else {
                    preset(p)
                };
                // Reshape the lists: truncate, or repeat their first entry.
                fn resize<T: Copy, const N: usize>(v: &mut heapless::Vec<T, N>, n: usize) {
                    if let Some(&first) = v.first() {
                        v.truncate(n);
                        // Up to the capacity: a list cannot be longer on the wire.
                        while v.len() < n.min(N) {
                            let _ = v.push(first);
                        }
                    }
                }
                resize(&mut c.targets, nt);
                resize(&mut c.sensing_zones, ns);
                resize(&mut c.comm_zones, nc);
                if flip_control {
                    c.control = match c.control {
                        protocol::ControlCost::Norm { .. } => protocol::ControlCost::Squared,
                        protocol::ControlCost::Squared => protocol::ControlCost::Norm { eta: 1e-4 },
                    };
                }
                if flip_ws {
                    c.workspace = match c.workspace {
                        Some(_) => None,
                        None => Some([-20.0, -20.0, 20.0, 20.0]),
                    };
                }
                if let Some(n) = robots {
                    c.n_robots = n;
                }
                if let Some(i) = iterations {
                    c.solver.max_iterations = i;
                }
                for (field, entry, v) in sets {
                    set_field(&mut c, field, entry, v);
                }
                let mut bytes = config_bytes(&c);
                if let Some((i, x)) = corrupt {
                    let n = bytes.len();
                    bytes[i % n] ^= x.max(1);
                }
                bytes
            },
        )
}

/// One record's TickInput for `n` robots (give or take one), its time left to the caller.
fn arb_tick(n: usize) -> impl Strategy<Value = TickInput> {
    let robots = prop_oneof![
        8 => Just(n),
        1 => Just(n.saturating_sub(1)),
        1 => Just(n + 1),
    ];
    let coord = prop_oneof![
        8 => -2_000i32..2_000,
        1 => select(vec![i32::MIN, i32::MAX, 0]),
    ];
    let robot = (
        [coord.clone(), coord],
        prop::bool::weighted(0.9),
        any::<bool>(),
        // The targets it measures: any of the 8 indices, most of them unknown to the preset.
        prop_oneof![3 => 0u8..4, 1 => any::<u8>()],
        proptest::collection::vec((any::<u16>(), any::<u16>()), MAX_TARGETS),
    );
    robots
        .prop_flat_map(move |n| proptest::collection::vec(robot.clone(), n))
        .prop_map(|rs| {
            let mut t = TickInput::default();
            for (i, (pos_cm, sensor_ok, link_ok, mask, ms)) in rs.into_iter().enumerate() {
                let _ = t.robots.push(RobotInput {
                    pos_cm,
                    vel_mm_s: [pos_cm[0] as i16, pos_cm[1] as i16],
                    sensor_ok,
                    link_ok,
                });
                for (j, (range_cm, bearing)) in ms.into_iter().enumerate() {
                    if mask & (1 << j) != 0 {
                        let _ = t.measurements.push(Measurement {
                            robot: i as u8,
                            target: j as u8,
                            range_cm: range_cm % 3_000,
                            bearing: Bearing(bearing),
                        });
                    }
                }
            }
            t
        })
}

/// A `tick_input` run: a preset, the scalar, and up to eight records with mostly advancing
/// times and sequence numbers, some duplicate, stale or wrapped, some entries poisoned.
fn arb_tick_bytes() -> impl Strategy<Value = Vec<u8>> {
    (0..PRESETS, any::<bool>())
        .prop_flat_map(|(p, f64_planner)| {
            let n = usize::from(preset(p).n_robots);
            let op = prop_oneof![
                8 => Just(0u8),
                1 => (0u8..64).prop_map(|k| k << 2),
                2 => Just(1u8),
                2 => (0u8..4).prop_map(|k| (k << 2) | 2),
                1 => (0u8..4).prop_map(|k| (k << 2) | 3),
            ];
            let poison = prop_oneof![3 => Just(0u8), 1 => any::<u8>().prop_map(|x| x | 0x80)];
            let dt = prop_oneof![8 => 1u32..300, 1 => Just(0u32), 1 => any::<u32>()];
            let record = (op, poison, dt, arb_tick(n));
            (
                Just((p << 1) | u8::from(f64_planner)),
                proptest::collection::vec(record, 1..=props::MAX_TICKS_PER_RUN),
            )
        })
        .prop_map(|(head, records)| {
            let mut bytes = vec![head];
            let mut time: u32 = 0;
            for (op, poison, dt, mut t) in records {
                time = time.wrapping_add(dt);
                t.time_ms = time;
                bytes.extend(tick_record(op, poison, &t));
            }
            bytes
        })
}

proptest! {
    // A case runs two Servers and up to eight ticks (config) or 24 solves (tick_input): the
    // counts keep each test to a few seconds. The fuzz targets run the same checks unbounded.
    #![proptest_config(ProptestConfig::with_cases(8192))]

    #[test]
    fn config_fuzz_property_holds_on_edge_value_configs(bytes in arb_config_bytes()) {
        props::check_config(&bytes);
    }

    #[test]
    fn tick_input_fuzz_property_holds_on_generated_sequences(bytes in arb_tick_bytes()) {
        props::check_tick_input(&bytes);
    }
}
