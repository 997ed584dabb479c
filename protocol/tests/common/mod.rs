//! Shared test data: one fixed instance of every message, and proptest strategies.
#![allow(dead_code)]
#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: counts and indices below the capacities"
)]

use heapless::{String, Vec};
use proptest::collection::vec;
use proptest::prelude::*;
use protocol::*;

/// The team key of the tests.
pub const TEAM: Key = Key([0x5A; 32]);
/// The host's nonce of the tests' session.
pub const NONCE_H: [u8; 16] = [0x11; 16];
/// The planner's nonce of the tests' session.
pub const NONCE_P: [u8; 16] = [0x22; 16];

/// The tests' session key (TEAM, NONCE_H, NONCE_P), prepared for frames.
pub fn session_key() -> auth::FrameKey {
    auth::FrameKey::new(&auth::session_key(&TEAM, &NONCE_H, &NONCE_P))
}

/// The wire bytes of `msg` as the host sends it in the tests' session: a Hello under TEAM with
/// counter 0, anything else under the session key with `counter`.
pub fn host_wire(msg: &Message, seq: u32, counter: u32) -> std::vec::Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = if matches!(msg, Message::Hello(_)) {
        let k = auth::FrameKey::new(&TEAM);
        encode_signed(msg, seq, &k, auth::HOST_TO_PLANNER, 0, &mut buf)
    } else {
        encode_signed(
            msg,
            seq,
            &session_key(),
            auth::HOST_TO_PLANNER,
            counter,
            &mut buf,
        )
    }
    .unwrap();
    buf[..n].to_vec()
}

/// The wire bytes of `msg` as its sender sends it in the tests' session: the host for the
/// kinds the planner receives ([`host_wire`]), else the planner (session key, planner → host,
/// `counter`).
pub fn sender_wire(msg: &Message, seq: u32, counter: u32) -> std::vec::Vec<u8> {
    if msg.kind().received_by(Role::Planner) {
        return host_wire(msg, seq, counter);
    }
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = match msg {
        // A HelloAck goes under the session key its own nonce names, with counter 0.
        Message::HelloAck(a) => {
            let k = auth::FrameKey::new(&auth::session_key(&TEAM, &NONCE_H, &a.nonce_p));
            encode_signed(msg, seq, &k, auth::PLANNER_TO_HOST, 0, &mut buf)
        }
        _ => encode_signed(
            msg,
            seq,
            &session_key(),
            auth::PLANNER_TO_HOST,
            counter,
            &mut buf,
        ),
    }
    .unwrap();
    buf[..n].to_vec()
}

/// The auth, in the tests' session, of the end that receives `msg` sent with header `seq`
/// ([`sender_wire`]): for a HelloAck, a host whose Hello (NONCE_H) with that seq is in flight.
pub fn receiver_for(msg: &Message, seq: u32) -> LinkAuth {
    if msg.kind().received_by(Role::Planner) {
        return planner_in_session();
    }
    if matches!(msg, Message::HelloAck(_)) {
        let mut h = LinkAuth::new(Role::Host, &TEAM);
        let mut buf = [0u8; MAX_FRAME_LEN];
        encode_frame(&Message::Hello(Hello::new(NONCE_H)), seq, &mut h, &mut buf).unwrap();
        return h;
    }
    host_in_session()
}

/// A planner's auth with the tests' session in force (its counter 1 seen: the Heartbeat that
/// promoted it).
pub fn planner_in_session() -> LinkAuth {
    let mut p = LinkAuth::new(Role::Planner, &TEAM);
    let mut hello = host_wire(&Message::Hello(Hello::new(NONCE_H)), 1, 0);
    let n = hello.len() - 1;
    decode_frame(&mut hello[..n], &mut p).unwrap();
    let ack = Message::HelloAck(HelloAck {
        protocol_version: PROTOCOL_VERSION,
        capacities: Capacities::THIS,
        features: Features::ALL,
        nonce_p: NONCE_P,
    });
    let mut buf = [0u8; MAX_FRAME_LEN];
    encode_frame(&ack, 1, &mut p, &mut buf).unwrap();
    let mut hb = host_wire(&Message::Heartbeat, 2, 1);
    let n = hb.len() - 1;
    decode_frame(&mut hb[..n], &mut p).unwrap();
    assert!(p.has_session());
    p
}

/// A host's auth with the tests' session in force, its counter 1 spent (on the Heartbeat that
/// promoted the session at [`planner_in_session`]): its next counter is 2.
pub fn host_in_session() -> LinkAuth {
    let mut h = LinkAuth::new(Role::Host, &TEAM);
    let mut buf = [0u8; MAX_FRAME_LEN];
    encode_frame(&Message::Hello(Hello::new(NONCE_H)), 1, &mut h, &mut buf).unwrap();
    let ack = Message::HelloAck(HelloAck {
        protocol_version: PROTOCOL_VERSION,
        capacities: Capacities::THIS,
        features: Features::ALL,
        nonce_p: NONCE_P,
    });
    let n = encode_signed(&ack, 1, &session_key(), auth::PLANNER_TO_HOST, 0, &mut buf).unwrap();
    decode_frame(&mut buf[..n - 1], &mut h).unwrap();
    assert!(h.has_session());
    encode_frame(&Message::Heartbeat, 2, &mut h, &mut buf).unwrap();
    h
}

/// Parses wire bytes (delimiter included) without authenticating them.
pub fn parse(wire: &[u8]) -> (Header, Message, auth::Trailer) {
    let mut b = wire.to_vec();
    let n = b.len() - 1;
    let f = parse_frame(&mut b[..n]).unwrap();
    (f.header, f.message, f.trailer)
}

/// Finite or infinite f32s (not NaN, so that `==` is a fair round-trip check).
pub fn f32_any() -> impl Strategy<Value = f32> {
    use proptest::num::f32::*;
    NORMAL | SUBNORMAL | ZERO | INFINITE
}

pub fn sample_config() -> Config {
    Config {
        dt_s: 0.1,
        limits: RobotLimits {
            speed: SpeedLimit::Norm { v_max_mps: 1.5 },
            accel_mps2: Some(2.0),
            standoff: Some(Standoff {
                distance_m: 0.5,
                eps: 0.05,
            }),
            failsafe: Failsafe {
                mode: FailsafeMode::Retreat,
                after_ticks: 1,
            },
        },
        workspace: Some([-20.0, -20.0, 20.0, 20.0]),
        w_trace: 1.0,
        w_control: 0.1,
        w_smooth: 0.02,
        w_reverse: 10.0,
        control: ControlCost::Norm { eta: 1e-4 },
        sensor: SensorModel {
            range_peak: 15.0,
            range_shape: 0.2,
            bearing_peak: 15.0,
            bearing_shape: 0.2,
        },
        motion: MotionModel::ConstantVelocity,
        process_noise: 0.05,
        n_robots: 4,
        targets: Vec::from_slice(&[
            TargetPrior {
                mean: [5.0, 5.0, 0.5, 0.0],
                cov: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.25, 0.0, 0.25],
            },
            TargetPrior {
                mean: [-8.0, -10.0, 0.0, -0.5],
                cov: [2.0, 0.1, 0.0, 0.0, 2.0, 0.0, 0.0, 0.25, 0.0, 0.25],
            },
        ])
        .unwrap(),
        sensing_zones: Vec::from_slice(&[SensingZone {
            mean: [0.0, 8.0],
            cov: [0.2, 0.0, 0.2],
            radius_m: 3.0,
            eps: 0.1,
        }])
        .unwrap(),
        comm_zones: Vec::from_slice(&[CommZone {
            mean: [-5.0, 0.0],
            cov: [0.5, 0.1, 0.5],
            delta: 2.0,
            eps: 0.9,
        }])
        .unwrap(),
        comm_range_m: 15.0,
        min_separation_m: 1.0,
        solver: SolverSettings {
            max_iterations: 200,
            tolerance: Some(1e-4),
        },
        belief: BeliefMode::Posterior,
        jammed: JammedPolicy::Rescue,
        parked: ParkedPolicy::Pull,
    }
}

/// A Config at every capacity, so that it needs more than one chunk.
pub fn full_config() -> Config {
    let mut c = sample_config();
    c.n_robots = MAX_ROBOTS as u8;
    c.targets.clear();
    for i in 0..MAX_TARGETS {
        let t = TargetPrior {
            mean: [i as f32, -(i as f32), 0.1, 0.2],
            cov: [1.5; 10],
        };
        c.targets.push(t).unwrap();
    }
    c.sensing_zones.clear();
    c.comm_zones.clear();
    for i in 0..MAX_SENSING_ZONES {
        let z = SensingZone {
            mean: [i as f32 * 3.3, 1.0],
            cov: [0.2, 0.01, 0.3],
            radius_m: 2.5,
            eps: 0.05,
        };
        c.sensing_zones.push(z).unwrap();
    }
    for i in 0..MAX_COMM_ZONES {
        let z = CommZone {
            mean: [-(i as f32) * 2.7, 4.0],
            cov: [0.4, 0.0, 0.4],
            delta: 1.5,
            eps: 0.8,
        };
        c.comm_zones.push(z).unwrap();
    }
    c
}

pub fn sample_tick_input() -> TickInput {
    let mut t = TickInput {
        time_ms: 95_300,
        ..TickInput::default()
    };
    let robots = [
        ([320, -450], [700, -700], true, true),
        ([1270, 810], [0, 0], true, false),
        ([-1530, 220], [-1000, 35], false, true),
    ];
    for (pos_cm, vel_mm_s, sensor_ok, link_ok) in robots {
        let r = RobotInput {
            pos_cm,
            vel_mm_s,
            sensor_ok,
            link_ok,
        };
        t.robots.push(r).unwrap();
    }
    for (robot, target, range_cm, bearing) in [
        (0, 0, 957, 0x4000),
        (0, 1, 1312, 0xC123),
        (2, 1, 200, 0x8000),
    ] {
        let m = Measurement {
            robot,
            target,
            range_cm,
            bearing: Bearing(bearing),
        };
        t.measurements.push(m).unwrap();
    }
    t
}

pub fn sample_tick_output() -> TickOutput {
    TickOutput {
        commands: Vec::from_slice(&[
            Command {
                vel_mm_s: [1500, -1500],
            },
            Command {
                vel_mm_s: [730, -1200],
            },
            Command { vel_mm_s: [0, 5] },
        ])
        .unwrap(),
        telemetry: Telemetry {
            status: Status::IterationLimit,
            iterations: 50,
            objective: 12.34,
            trace: Vec::from_slice(&[0.81, 1.27]).unwrap(),
            cost: 1_680_000,
        },
    }
}

/// One instance of every message kind, in kind order (the config transfer is sample_config's).
pub fn sample_messages() -> [Message; 9] {
    let mut split = ConfigSplitter::new(&sample_config()).unwrap();
    let begin = split.next().unwrap();
    let chunk = split.next().unwrap();
    [
        Message::Hello(Hello::new(NONCE_H)),
        Message::HelloAck(HelloAck {
            protocol_version: PROTOCOL_VERSION,
            capacities: Capacities::THIS,
            features: Features::ALL,
            nonce_p: NONCE_P,
        }),
        begin,
        chunk,
        Message::TickInput(sample_tick_input()),
        Message::TickOutput(sample_tick_output()),
        Message::Nack(Nack::new(
            NackCode::InvalidConfig,
            "sensing_zones[1].cov: not positive definite",
        )),
        Message::Heartbeat,
        Message::ConfigAck(ConfigAck { crc32: 0x1b40_a55e }),
    ]
}

// ---- proptest strategies --------------------------------------------------------------------

pub fn arb_tick_input() -> impl Strategy<Value = TickInput> {
    (
        any::<u32>(),
        vec(
            (
                any::<[i32; 2]>(),
                any::<[i16; 2]>(),
                any::<bool>(),
                any::<bool>(),
            ),
            0..=MAX_ROBOTS,
        ),
    )
        .prop_flat_map(|(time_ms, robots)| {
            let n = robots.len();
            // For each (robot, target) pair: measured or not, with values.
            vec((any::<bool>(), any::<u16>(), any::<u16>()), n * MAX_TARGETS).prop_map(
                move |pairs| {
                    let mut t = TickInput {
                        time_ms,
                        ..TickInput::default()
                    };
                    for &(pos_cm, vel_mm_s, sensor_ok, link_ok) in &robots {
                        t.robots
                            .push(RobotInput {
                                pos_cm,
                                vel_mm_s,
                                sensor_ok,
                                link_ok,
                            })
                            .unwrap();
                    }
                    for (i, &(on, range_cm, b)) in pairs.iter().enumerate() {
                        if on {
                            t.measurements
                                .push(Measurement {
                                    robot: (i / MAX_TARGETS) as u8,
                                    target: (i % MAX_TARGETS) as u8,
                                    range_cm,
                                    bearing: Bearing(b),
                                })
                                .unwrap();
                        }
                    }
                    t
                },
            )
        })
}

pub fn arb_status() -> impl Strategy<Value = Status> {
    prop_oneof![
        Just(Status::Solved),
        Just(Status::IterationLimit),
        Just(Status::Infeasible),
        Just(Status::Stalled),
        Just(Status::NumericalFault),
    ]
}

pub fn arb_tick_output() -> impl Strategy<Value = TickOutput> {
    (
        vec(any::<[i16; 2]>(), 0..=MAX_ROBOTS),
        arb_status(),
        any::<u16>(),
        f32_any(),
        vec(f32_any(), 0..=MAX_TARGETS),
        any::<u32>(),
    )
        .prop_map(
            |(cmds, status, iterations, objective, trace, cost)| TickOutput {
                commands: cmds
                    .into_iter()
                    .map(|vel_mm_s| Command { vel_mm_s })
                    .collect(),
                telemetry: Telemetry {
                    status,
                    iterations,
                    objective,
                    trace: Vec::from_slice(&trace).unwrap(),
                    cost,
                },
            },
        )
}

pub fn arb_nack() -> impl Strategy<Value = Nack> {
    let code = prop_oneof![
        Just(NackCode::InvalidConfig),
        Just(NackCode::CapacityExceeded),
        Just(NackCode::NotConfigured),
        Just(NackCode::StaleSequence),
        Just(NackCode::BadChunk),
        Just(NackCode::UnsupportedVersion),
        Just(NackCode::UnexpectedMessage),
        Just(NackCode::InvalidInput),
    ];
    (code, "\\PC{0,70}").prop_map(|(code, s)| {
        let n = Nack::new(code, &s);
        let mut detail: String<NACK_DETAIL_LEN> = String::new();
        detail.push_str(&n.detail).unwrap();
        Nack { code, detail }
    })
}

pub fn arb_config() -> impl Strategy<Value = Config> {
    let target = (any::<[u32; 4]>(), any::<[u32; 10]>()).prop_map(|(m, c)| TargetPrior {
        mean: m.map(finite),
        cov: c.map(finite),
    });
    let szone = (any::<[u32; 6]>(), any::<[u32; 1]>()).prop_map(|(a, b)| SensingZone {
        mean: [finite(a[0]), finite(a[1])],
        cov: [finite(a[2]), finite(a[3]), finite(a[4])],
        radius_m: finite(a[5]),
        eps: finite(b[0]),
    });
    let czone = any::<[u32; 7]>().prop_map(|a| CommZone {
        mean: [finite(a[0]), finite(a[1])],
        cov: [finite(a[2]), finite(a[3]), finite(a[4])],
        delta: finite(a[5]),
        eps: finite(a[6]),
    });
    (
        any::<[u32; 12]>(),
        proptest::option::of(any::<[u32; 4]>()),
        (
            any::<(bool, u32)>(),
            proptest::option::of(any::<u32>()),
            proptest::option::of(any::<[u32; 2]>()),
        ),
        any::<(bool, bool, u8, u16)>(),
        vec(target, 0..=MAX_TARGETS),
        vec(szone, 0..=MAX_SENSING_ZONES),
        vec(czone, 0..=MAX_COMM_ZONES),
        any::<(bool, u8)>(),
    )
        .prop_map(
            |(
                f,
                ws,
                ((speed_norm, speed), accel, standoff),
                (norm, cv, n_robots, max_iterations),
                t,
                s,
                c,
                (retreat, after_ticks),
            )| Config {
                dt_s: finite(f[0]),
                limits: RobotLimits {
                    speed: if speed_norm {
                        SpeedLimit::Norm {
                            v_max_mps: finite(speed),
                        }
                    } else {
                        SpeedLimit::Box {
                            u_max_mps: finite(speed),
                        }
                    },
                    accel_mps2: accel.map(finite),
                    standoff: standoff.map(|[d, e]| Standoff {
                        distance_m: finite(d),
                        eps: finite(e),
                    }),
                    failsafe: Failsafe {
                        mode: if retreat {
                            FailsafeMode::Retreat
                        } else {
                            FailsafeMode::Hold
                        },
                        after_ticks,
                    },
                },
                workspace: ws.map(|w| w.map(finite)),
                w_trace: finite(f[2]),
                w_control: finite(f[3]),
                w_smooth: finite(f[2]),
                w_reverse: finite(f[4]),
                control: if norm {
                    ControlCost::Norm { eta: finite(f[4]) }
                } else {
                    ControlCost::Squared
                },
                sensor: SensorModel {
                    range_peak: finite(f[5]),
                    range_shape: finite(f[6]),
                    bearing_peak: finite(f[7]),
                    bearing_shape: finite(f[8]),
                },
                motion: if cv {
                    MotionModel::ConstantVelocity
                } else {
                    MotionModel::RandomWalk
                },
                process_noise: finite(f[9]),
                n_robots,
                targets: Vec::from_slice(&t).unwrap(),
                sensing_zones: Vec::from_slice(&s).unwrap(),
                comm_zones: Vec::from_slice(&c).unwrap(),
                comm_range_m: finite(f[10]),
                min_separation_m: finite(f[11]),
                solver: SolverSettings {
                    max_iterations,
                    tolerance: (f[0] & 1 == 1).then(|| finite(f[0] ^ f[11])),
                },
                belief: if f[1] & 4 == 4 {
                    BeliefMode::Posterior
                } else {
                    BeliefMode::Prior
                },
                jammed: if f[1] & 1 == 1 {
                    JammedPolicy::Rescue
                } else {
                    JammedPolicy::Ignore
                },
                parked: if f[1] & 2 == 2 {
                    ParkedPolicy::Pull
                } else {
                    ParkedPolicy::Stay
                },
            },
        )
}

/// An f32 from raw bits, NaN mapped to a number so that `==` holds after a round trip.
pub fn finite(bits: u32) -> f32 {
    let x = f32::from_bits(bits);
    if x.is_nan() {
        1.0
    } else {
        x
    }
}

/// Any message, of any kind.
pub fn arb_message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (any::<u8>(), any::<[u8; 16]>()).prop_map(|(protocol_version, nonce_h)| {
            Message::Hello(Hello {
                protocol_version,
                nonce_h,
            })
        }),
        (
            any::<u8>(),
            any::<[u8; 4]>(),
            any::<[u16; 2]>(),
            any::<[u8; 16]>(),
            any::<[bool; 3]>()
        )
            .prop_map(|(v, c, l, nonce_p, f)| {
                Message::HelloAck(HelloAck {
                    protocol_version: v,
                    nonce_p,
                    features: Features {
                        belief: f[0],
                        rescue: f[1],
                        screening: f[2],
                    },
                    capacities: Capacities {
                        max_robots: c[0],
                        max_targets: c[1],
                        max_sensing_zones: c[2],
                        max_comm_zones: c[3],
                        max_frame_len: l[0],
                        config_chunk_len: l[1],
                    },
                })
            }),
        any::<(u16, u8, u32)>().prop_map(|(total_len, chunk_count, crc32)| {
            Message::ConfigBegin(ConfigBegin {
                total_len,
                chunk_count,
                crc32,
            })
        }),
        (any::<u8>(), vec(any::<u8>(), 0..=CONFIG_CHUNK_LEN)).prop_map(|(index, d)| {
            Message::ConfigChunk(ConfigChunk {
                index,
                data: Vec::from_slice(&d).unwrap(),
            })
        }),
        arb_tick_input().prop_map(Message::TickInput),
        arb_tick_output().prop_map(Message::TickOutput),
        arb_nack().prop_map(Message::Nack),
        Just(Message::Heartbeat),
        any::<u32>().prop_map(|crc32| Message::ConfigAck(ConfigAck { crc32 })),
    ]
}
