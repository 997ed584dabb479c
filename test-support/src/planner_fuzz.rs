//! The properties the planner's fuzz targets check, one function per target.
//!
//! One source of truth: the cargo-fuzz targets in `firmware/planner/fuzz/fuzz_targets/` call
//! these on the fuzzer's bytes, and `firmware/planner/tests/fuzz_props.rs` calls them on
//! proptest's bytes in the default test suite. Each function panics exactly when its
//! property fails and returns normally on any input that upholds it. See `docs/FUZZING.md`.
//!
//! Both targets go in through the planner's real entry path, [`Server::handle`]: a Config as
//! the bytes its ConfigBegin/ConfigChunk transfer carries, a TickInput as the payload of a
//! frame (CRC and COBS made valid here, so that the fuzzer spends its time past them).
#![allow(
    clippy::cast_possible_truncation,
    reason = "indices below the capacities (the inputs are built within them); the wire form rounds f64 to f32 on purpose"
)]

use nalgebra::{Matrix2, Matrix4};
use planner::capacity::{MAX_COMM_ZONES, MAX_ROBOTS, MAX_SENSING_ZONES, MAX_TARGETS};
use planner::model::{Config, ConfigError, ControlCost, Field, Reason, RobotLimits, SpeedLimit};
use planner::serve::{NoClock, Server};
use planner::tick::{Planner, TickError, TickInput, TickOutput};
use planner::wire::{parse_config, parse_tick};
use planner::{Kernel, Real};
use protocol::config::chunk_count;
use protocol::frame::{cobs_encode, cobs_max_len, parse_frame, FRAME_CRC, MAX_RAW_LEN};
use protocol::units::mm_s_from_mps;
use protocol::{
    ConfigAssembler, ConfigBegin, ConfigChunk, ConfigSplitter, Header, Kind, Message, NackCode,
    PROTOCOL_VERSION,
};

/// Most TickInputs one `tick_input` run feeds (each costs up to three solves).
pub const MAX_TICKS_PER_RUN: usize = 8;
/// An accepted fuzzed Config is ticked only if its solver work bound, iterations × constraints
/// ([`tick_work`]), is at most this: a run must stay cheap (a full-capacity Config's tick costs
/// ~50 ms under the fuzzer's instrumentation; the work bound is `tests/work_bounds.rs`'s).
pub const MAX_TICKED_WORK: u64 = 20_000;

/// The iteration cap times the constraint count at full neighbourhood (robot × sensing zone,
/// robot × neighbour × communication zone, robot pairs).
pub fn tick_work(w: &protocol::Config) -> u64 {
    let n = u64::from(w.n_robots);
    let standoff = if w.limits.standoff.is_some() {
        w.targets.len() as u64
    } else {
        0
    };
    let discs = u64::from(matches!(w.limits.speed, protocol::SpeedLimit::Norm { .. }))
        + u64::from(w.limits.accel_mps2.is_some());
    let constraints = n * (w.sensing_zones.len() as u64 + standoff + discs)
        + n * n.saturating_sub(1) * w.comm_zones.len() as u64
        + n * n.saturating_sub(1) / 2;
    u64::from(w.solver.max_iterations) * constraints.max(1)
}

// ---- the known-good Configs -----------------------------------------------------------------

/// Number of preset Configs the `tick_input` target picks from.
pub const PRESETS: u8 = 3;

/// A valid wire Config: 0 one robot and one target, nothing else; 1 three robots, one target,
/// a sensing and a communication zone; 2 four robots, two targets, a workspace box, minimum
/// separation, squared control cost and random-walk targets.
pub fn preset(i: u8) -> protocol::Config {
    use protocol::{
        CommZone, ControlCost, MotionModel, SensingZone, SensorModel, SolverSettings, TargetPrior,
    };
    let target = |x: f32, y: f32| TargetPrior {
        mean: [x, y, 0.1, 0.0],
        cov: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.25, 0.0, 0.25],
    };
    let mut c = protocol::Config {
        dt_s: 0.1,
        limits: protocol::RobotLimits {
            speed: protocol::SpeedLimit::Box { u_max_mps: 1.0 },
            accel_mps2: None,
            standoff: None,
            failsafe: protocol::Failsafe {
                mode: protocol::FailsafeMode::Hold,
                after_ticks: 1,
            },
        },
        workspace: None,
        w_trace: 1.0,
        w_control: 1e-3,
        w_smooth: 0.0,
        w_reverse: 0.0,
        control: ControlCost::Norm { eta: 1e-4 },
        sensor: SensorModel {
            range_peak: 15.0,
            range_shape: 0.2,
            bearing_peak: 15.0,
            bearing_shape: 0.2,
        },
        motion: MotionModel::ConstantVelocity,
        process_noise: 0.01,
        n_robots: 1,
        targets: heapless::Vec::new(),
        sensing_zones: heapless::Vec::new(),
        comm_zones: heapless::Vec::new(),
        comm_range_m: 10.0,
        min_separation_m: 0.2,
        solver: SolverSettings {
            max_iterations: 50,
            tolerance: Some(1e-6),
        },
        belief: protocol::BeliefMode::Prior,
        jammed: protocol::JammedPolicy::Ignore,
        parked: protocol::ParkedPolicy::Stay,
    };
    let _ = c.targets.push(target(2.0, 0.0));
    let sensing = SensingZone {
        mean: [0.0, 2.0],
        cov: [0.1, 0.0, 0.1],
        radius_m: 0.5,
        eps: 0.1,
    };
    let comm = CommZone {
        mean: [0.0, -3.0],
        cov: [0.1, 0.02, 0.1],
        delta: 0.5,
        eps: 0.9,
    };
    match i % PRESETS {
        0 => {}
        1 => {
            c.n_robots = 3;
            c.limits = protocol::RobotLimits {
                speed: protocol::SpeedLimit::Norm { v_max_mps: 1.0 },
                accel_mps2: Some(2.0),
                standoff: Some(protocol::Standoff {
                    distance_m: 0.5,
                    eps: 0.05,
                }),
                failsafe: protocol::Failsafe {
                    mode: protocol::FailsafeMode::Retreat,
                    after_ticks: 2,
                },
            };
            let _ = c.sensing_zones.push(sensing);
            let _ = c.comm_zones.push(comm);
        }
        _ => {
            c.n_robots = 4;
            c.limits.speed = protocol::SpeedLimit::Box { u_max_mps: 1.5 };
            c.workspace = Some([-20.0, -20.0, 20.0, 20.0]);
            c.control = ControlCost::Squared;
            c.motion = MotionModel::RandomWalk;
            c.min_separation_m = 1.0;
            c.comm_range_m = 15.0;
            let _ = c.targets.push(target(-8.0, -10.0));
            let _ = c.sensing_zones.push(sensing);
            let _ = c.sensing_zones.push(SensingZone {
                mean: [6.0, 6.0],
                ..sensing
            });
            let _ = c.comm_zones.push(comm);
        }
    }
    c
}

// ---- driving a Server -----------------------------------------------------------------------

fn header(msg: &Message, seq: u32) -> Header {
    Header {
        version: PROTOCOL_VERSION,
        kind: msg.kind(),
        seq,
    }
}

/// Sends the transfer of `bytes` (a ConfigBegin with their length, chunk count and CRC, then
/// the chunks in order) and returns the Server's answer to the last message sent.
fn send_config_bytes<F: Kernel>(server: &mut Server<F>, bytes: &[u8]) -> Option<Message> {
    let begin = Message::ConfigBegin(ConfigBegin {
        total_len: u16::try_from(bytes.len()).unwrap_or(u16::MAX),
        chunk_count: u8::try_from(chunk_count(bytes.len())).unwrap_or(u8::MAX),
        crc32: FRAME_CRC.checksum(bytes),
    });
    let reply = server.handle(&header(&begin, 1), &begin, &mut NoClock);
    if reply.is_some() {
        return reply;
    }
    let mut last = None;
    for (i, piece) in bytes.chunks(protocol::CONFIG_CHUNK_LEN).enumerate() {
        let chunk = Message::ConfigChunk(ConfigChunk {
            index: i as u8,
            data: heapless::Vec::from_slice(piece).expect("a chunk fits"),
        });
        last = server.handle(&header(&chunk, 2 + i as u32), &chunk, &mut NoClock);
        if last.is_some() {
            break;
        }
    }
    last
}

/// The wire Config that `bytes` carry, through a fresh assembler (the Server's own path).
fn assemble(bytes: &[u8]) -> Option<protocol::Config> {
    let mut asm = ConfigAssembler::new();
    let begin = ConfigBegin {
        total_len: u16::try_from(bytes.len()).ok()?,
        chunk_count: u8::try_from(chunk_count(bytes.len())).ok()?,
        crc32: FRAME_CRC.checksum(bytes),
    };
    asm.begin(&begin).ok()?;
    let mut out = None;
    for (i, piece) in bytes.chunks(protocol::CONFIG_CHUNK_LEN).enumerate() {
        let chunk = ConfigChunk {
            index: i as u8,
            data: heapless::Vec::from_slice(piece).ok()?,
        };
        out = asm.chunk(&chunk).ok()?;
    }
    out
}

/// The postcard bytes of a wire Config, as its transfer carries them.
pub fn config_bytes(c: &protocol::Config) -> Vec<u8> {
    ConfigSplitter::new(c)
        .expect("a Config encodes")
        .bytes()
        .to_vec()
}

/// A TickInput for `n` robots on a line 3 m apart, each measuring every one of `targets`
/// targets at 5 m and a fixed bearing.
fn line_tick(n: usize, targets: usize, time_ms: u32) -> protocol::TickInput {
    let mut t = protocol::TickInput {
        time_ms,
        ..Default::default()
    };
    for i in 0..n.min(MAX_ROBOTS) {
        let _ = t.robots.push(protocol::RobotInput {
            pos_cm: [300 * i as i32 - 600, -50],
            vel_mm_s: [0, 0],
            sensor_ok: true,
            link_ok: true,
        });
        for j in 0..targets.min(MAX_TARGETS) {
            let _ = t.measurements.push(protocol::Measurement {
                robot: i as u8,
                target: j as u8,
                range_cm: 500,
                bearing: protocol::Bearing(0x1000 * j as u16),
            });
        }
    }
    t
}

/// The wire speed limit as (per-axis bound, norm bound) in m/s.
fn wire_speed(l: &protocol::RobotLimits) -> (f64, Option<f64>) {
    match l.speed {
        protocol::SpeedLimit::Box { u_max_mps } => (f64::from(u_max_mps), None),
        protocol::SpeedLimit::Norm { v_max_mps } => {
            (f64::from(v_max_mps), Some(f64::from(v_max_mps)))
        }
    }
}

/// Every wire command lies in the speed limit: the per-axis box, and the disc of a norm bound
/// (mm/s; the quantisation rounds toward zero, so it cannot leave either).
fn assert_wire_commands_in_box(
    out: &protocol::TickOutput,
    n: usize,
    limits: &protocol::RobotLimits,
) {
    assert_eq!(out.commands.len(), n, "one command per robot");
    let (per_axis, norm) = wire_speed(limits);
    let bound = per_axis * 1000.0;
    for c in &out.commands {
        for v in c.vel_mm_s {
            assert!(
                f64::from(v).abs() <= bound,
                "command {v} mm/s outside ±{bound}"
            );
        }
        if let Some(v_max) = norm {
            let [x, y] = c.vel_mm_s.map(f64::from);
            assert!(
                x.hypot(y) <= v_max * 1000.0,
                "command {c:?} faster than {v_max} m/s"
            );
        }
    }
}

/// Every planner command is finite and in the speed limit; every target's trace is finite.
fn assert_commands_in_box<F: Real>(out: &TickOutput<F>, n: usize, limits: &RobotLimits<F>) {
    assert_eq!(out.commands.len(), n, "one command per robot");
    let u_max = limits.speed.per_axis();
    for c in &out.commands {
        for v in c {
            assert!(v.finite(), "command {v:?} not finite");
            assert!(v.abs() <= u_max, "command {v:?} outside ±{u_max:?}");
        }
        if let SpeedLimit::Norm(v_max) = limits.speed {
            let norm = (c[0] * c[0] + c[1] * c[1]).root();
            assert!(norm <= v_max, "command {c:?} faster than {v_max:?}");
        }
    }
    // The estimates' traces; not the objective nor the planned traces: after a time gap of
    // days a target's covariance reaches 10¹² m², and an f32 planner's tr((A⁻¹ + S)⁻¹) then
    // cancels to ±∞ (the solver keeps its start, a finite command in the box).
    for tr in &out.traces {
        assert!(tr.finite(), "trace {tr:?}");
    }
}

/// One TickInput through the Server; it must be served, inside the box.
fn expect_served<F: Kernel>(
    server: &mut Server<F>,
    seq: u32,
    t: protocol::TickInput,
    limits: &protocol::RobotLimits,
) {
    let n = t.robots.len();
    let msg = Message::TickInput(t);
    match server.handle(&header(&msg, seq), &msg, &mut NoClock) {
        Some(Message::TickOutput(out)) => assert_wire_commands_in_box(&out, n, limits),
        other => panic!("tick {seq} not served: {other:?}"),
    }
}

// ---- target `config` ------------------------------------------------------------------------

/// Target `config`: arbitrary bytes as the payload of a Config transfer (what the ConfigChunks
/// carry), into a [`Server`] that already runs a known-good Config, once with an f32 planner
/// (the MCU's) and once with an f64 one (the host's).
///
/// Properties: no panic. If the bytes are no Config (bad length, not postcard), a BadChunk
/// Nack. If they are one, [`parse_config`] either
/// - accepts it: every number is finite and within its documented range (checked here
///   independently of `Config::validate`: dt, u_max, η, peaks, radii, δ, tolerance > 0; weights,
///   shapes, q, ranges ≥ 0; sensing ε in (0, 0.5), communication ε in (0.5, 1); covariances
///   symmetric positive definite; 1 ≤ robots ≤ capacity, lists as long as on the wire); the
///   Server acknowledged it with the transfer's CRC and runs exactly it; and (if its work bound
///   is at most [`MAX_TICKED_WORK`]) it serves two ticks inside its new u_max box; or
/// - refuses it with a typed error whose field really is out of its range for that reason; the
///   Server sent the matching Nack (InvalidConfig or CapacityExceeded, detail
///   "field: reason"), still runs the previous Config and still serves ticks.
pub fn check_config(data: &[u8]) {
    check_config_with::<f32>(data);
    check_config_with::<f64>(data);
    // One verdict for both precisions (model.rs, `Config::validate`).
    if let Some(wire) = assemble(data) {
        assert_eq!(
            parse_config::<f32>(&wire).err(),
            parse_config::<f64>(&wire).err(),
            "the f32 and f64 planners judged the same Config differently"
        );
    }
}

fn check_config_with<F: Kernel>(bytes: &[u8]) {
    let base_wire = preset(1);
    let base = parse_config::<F>(&base_wire).expect("the preset is valid");
    let mut server = Server::<F>::new();
    let ack = send_config_bytes(&mut server, &config_bytes(&base_wire));
    assert!(matches!(ack, Some(Message::ConfigAck(_))), "{ack:?}");
    let n_base = usize::from(base_wire.n_robots);
    expect_served(
        &mut server,
        10,
        line_tick(n_base, 1, 100),
        &base_wire.limits,
    );

    let reply = send_config_bytes(&mut server, bytes);
    let still_serving = |server: &mut Server<F>| {
        assert_eq!(
            server.stats().configs,
            1,
            "a refused Config was counted as applied"
        );
        let cfg = server.planner().expect("configured").config();
        assert!(cfg == &base, "a refused Config replaced the previous one");
        expect_served(server, 11, line_tick(n_base, 1, 200), &base_wire.limits);
    };
    let Some(wire) = assemble(bytes) else {
        assert!(
            matches!(&reply, Some(Message::Nack(n)) if n.code == NackCode::BadChunk),
            "bytes that are no Config: {reply:?}"
        );
        return still_serving(&mut server);
    };
    match parse_config::<F>(&wire) {
        Ok(cfg) => {
            assert_documented_ranges(&cfg, &wire);
            let crc = FRAME_CRC.checksum(bytes);
            assert!(
                matches!(&reply, Some(Message::ConfigAck(a)) if a.crc32 == crc),
                "an accepted Config: {reply:?}"
            );
            assert_eq!(server.stats().configs, 2);
            assert!(server.planner().expect("configured").config() == &cfg);
            if tick_work(&wire) <= MAX_TICKED_WORK {
                let n = cfg.n_robots;
                expect_served(
                    &mut server,
                    1,
                    line_tick(n, cfg.targets.len(), 0),
                    &wire.limits,
                );
                expect_served(&mut server, 2, line_tick(n, 0, 100), &wire.limits);
            }
        }
        Err(e) => {
            assert_names_a_bad_field(&e, &wire);
            let code = if e.reason == Reason::OverCapacity {
                NackCode::CapacityExceeded
            } else {
                NackCode::InvalidConfig
            };
            let want = protocol::Nack::new(code, &e.to_string());
            assert!(
                matches!(&reply, Some(Message::Nack(n)) if *n == want),
                "a refused Config ({e}): {reply:?}"
            );
            still_serving(&mut server);
        }
    }
}

/// The smallest eigenvalue and the largest |entry| of a symmetric 2×2 matrix, in f64.
fn eigen2(m: &Matrix2<f64>) -> (f64, f64) {
    (m.symmetric_eigenvalues().min(), m.amax())
}

/// The same for a 4×4 matrix.
fn eigen4(m: &Matrix4<f64>) -> (f64, f64) {
    (m.symmetric_eigenvalues().min(), m.amax())
}

/// F is f32 (the wire's own precision), not f64.
fn is_f32<F: Real>() -> bool {
    !F::lit(1e300).finite()
}

/// Machine epsilon, largest finite and smallest normal value of F.
fn limits<F: Real>() -> (f64, f64, f64) {
    if is_f32::<F>() {
        (
            f64::from(f32::EPSILON),
            f64::from(f32::MAX),
            f64::from(f32::MIN_POSITIVE),
        )
    } else {
        (f64::EPSILON, f64::MAX, f64::MIN_POSITIVE)
    }
}

/// Symmetric (to the validation's relative 1e-6) and positive definite to the precision of F:
/// the smallest eigenvalue (in f64) above −64·ε_F·max|entry|.
fn spd<F: Real>(symmetric_gap: f64, (lambda, scale): (f64, f64)) -> bool {
    let (eps, _, _) = limits::<F>();
    scale.is_finite() && symmetric_gap <= 1e-6 * scale && lambda > -64.0 * eps * scale
}

fn spd2<F: Real>(m: &Matrix2<F>) -> bool {
    let m = m.map(|v| v.to_f64());
    m.iter().all(|v| v.is_finite()) && spd::<F>((m - m.transpose()).amax(), eigen2(&m))
}

fn spd4<F: Real>(m: &Matrix4<F>) -> bool {
    let m = m.map(|v| v.to_f64());
    m.iter().all(|v| v.is_finite()) && spd::<F>((m - m.transpose()).amax(), eigen4(&m))
}

/// Not positive definite to the precision of F, or so large or so small that F cannot form
/// the products of its entries (the f32 validation then refuses it: a refusal on the safe
/// side, and only for covariances of more than 10¹⁸ m² or less than 10⁻¹⁵ m²).
///
/// Since the validation judges every covariance in f32 with a conditioning margin
/// (`planner::model::bounds::COV_CONDITION`): a refused one has its smallest eigenvalue below
/// that margin × its largest entry, up to f32's rounding, whatever F is.
fn not_clearly_spd(n: usize, (lambda, scale): (f64, f64)) -> bool {
    let eps = f64::from(f32::EPSILON);
    let margin = f64::from(planner::model::bounds::COV_CONDITION);
    // Entries so small that their products (the f32 check's determinant, its Cholesky's
    // squares) fall below f32's normal range: the check cannot tell such a matrix from a
    // singular one, and refusing it is right (a covariance of 10⁻⁴⁵ m² is no uncertainty an
    // f32 filter can carry). Found by the fuzz: diag(1.4·10⁻⁴⁵, 1.4·10⁻⁴⁵), refused.
    let underflows = scale * scale < f64::from(f32::MIN_POSITIVE);
    underflows || lambda <= margin * scale + 64.0 * eps * scale * n as f64
}

/// Whether a finite wire value of `field` is above its upper bound (`planner::model::bounds`;
/// for a coordinate, its magnitude).
fn over_bound(field: Field, v: &[f64]) -> bool {
    use planner::model::bounds as B;
    let over = |x: &f64, b: f32| x.is_finite() && x.abs() > f64::from(b);
    match field {
        Field::TargetMean(_) => {
            v[..2].iter().any(|x| over(x, B::POSITION_M))
                || v[2..].iter().any(|x| over(x, B::TARGET_SPEED_MPS))
        }
        f => {
            // Every bound is an integer ≥ 1, exact in f32.
            let b = f.upper_bound() as f32;
            b > 0.0 && v.iter().any(|x| over(x, b))
        }
    }
}

/// An accepted Config: every number finite and in its documented range (model.rs), the lists
/// as long as on the wire and within capacity.
fn assert_documented_ranges<F: Real>(c: &Config<F>, w: &protocol::Config) {
    let f = |v: F| v.to_f64();
    let pos = |v: F, name: &str| assert!(f(v).is_finite() && f(v) > 0.0, "{name} = {v:?}");
    let nonneg = |v: F, name: &str| assert!(f(v).is_finite() && f(v) >= 0.0, "{name} = {v:?}");
    let finite = |v: F, name: &str| assert!(f(v).is_finite(), "{name} = {v:?}");
    pos(c.dt, "dt");
    pos(c.limits.speed.per_axis(), "limits.speed");
    {
        use planner::model::bounds as B;
        let le = |v: F, b: f32, name: &str| assert!(f(v).abs() <= f64::from(b), "{name} = {v:?}");
        le(c.dt, B::DT_S, "dt");
        le(c.limits.speed.per_axis(), B::SPEED_MPS, "limits.speed");
        if let Some(a) = c.limits.accel {
            le(a, B::ACCEL_MPS2, "limits.accel");
        }
        le(c.w_trace, B::WEIGHT, "w_trace");
        le(c.w_control, B::WEIGHT, "w_control");
        le(c.process_noise, B::PROCESS_NOISE, "process_noise");
        le(c.comm_range, B::RANGE_M, "comm_range");
        le(c.min_separation, B::DISTANCE_M, "min_separation");
        for t in &c.targets {
            t.cov.iter().for_each(|v| le(*v, B::COV, "target cov"));
            le(t.mean[0], B::POSITION_M, "target mean");
            le(t.mean[3], B::TARGET_SPEED_MPS, "target velocity");
        }
        for z in &c.sensing_zones {
            le(z.radius, B::DISTANCE_M, "sensing radius");
            z.cov.iter().for_each(|v| le(*v, B::COV, "sensing cov"));
        }
        for z in &c.comm_zones {
            le(z.delta, B::COMM_DELTA, "comm delta");
            le(z.mean.y, B::POSITION_M, "comm mean");
        }
        assert!(c.solver.max_iterations <= B::MAX_ITERATIONS);
    }
    if let Some(a) = c.limits.accel {
        pos(a, "limits.accel");
    }
    if let Some(s) = c.limits.standoff {
        pos(s.distance, "limits.standoff");
        let e = f(s.eps);
        assert!(e > 0.0 && e < 0.5, "limits.standoff_eps = {e}");
    }
    if let Some(ws) = &c.workspace {
        for v in [ws.min.x, ws.min.y, ws.max.x, ws.max.y] {
            finite(v, "workspace");
        }
        assert!(
            ws.min.x < ws.max.x && ws.min.y < ws.max.y,
            "empty workspace"
        );
    }
    nonneg(c.w_trace, "w_trace");
    nonneg(c.w_control, "w_control");
    if let ControlCost::Norm { eta } = c.control {
        pos(eta, "eta");
    }
    pos(c.sensor.range_peak, "range_peak");
    nonneg(c.sensor.range_shape, "range_shape");
    pos(c.sensor.bearing_peak, "bearing_peak");
    nonneg(c.sensor.bearing_shape, "bearing_shape");
    nonneg(c.process_noise, "process_noise");
    assert!(
        (1..=MAX_ROBOTS).contains(&c.n_robots),
        "n_robots {}",
        c.n_robots
    );
    assert_eq!(c.n_robots, usize::from(w.n_robots));
    assert_eq!(c.targets.len(), w.targets.len());
    assert_eq!(c.sensing_zones.len(), w.sensing_zones.len());
    assert_eq!(c.comm_zones.len(), w.comm_zones.len());
    assert!(c.targets.len() <= MAX_TARGETS);
    assert!(c.sensing_zones.len() <= MAX_SENSING_ZONES);
    assert!(c.comm_zones.len() <= MAX_COMM_ZONES);
    for t in &c.targets {
        t.mean.iter().for_each(|v| finite(*v, "target mean"));
        assert!(spd4(&t.cov), "target cov not SPD: {:?}", t.cov);
    }
    for z in &c.sensing_zones {
        finite(z.mean.x, "sensing mean");
        finite(z.mean.y, "sensing mean");
        assert!(spd2(&z.cov), "sensing cov not SPD: {:?}", z.cov);
        pos(z.radius, "sensing radius");
        assert!(f(z.eps) > 0.0 && f(z.eps) < 0.5, "sensing eps {:?}", z.eps);
    }
    for z in &c.comm_zones {
        finite(z.mean.x, "comm mean");
        finite(z.mean.y, "comm mean");
        assert!(spd2(&z.cov), "comm cov not SPD: {:?}", z.cov);
        pos(z.delta, "comm delta");
        assert!(f(z.eps) > 0.5 && f(z.eps) < 1.0, "comm eps {:?}", z.eps);
    }
    nonneg(c.comm_range, "comm_range");
    nonneg(c.min_separation, "min_separation");
    if let Some(tol) = c.solver.tolerance {
        pos(tol, "solver.tolerance");
    }
    assert!(c.solver.max_iterations >= 1);
}

/// The values of one field of the wire Config, in f64 (exact: they are f32 on the wire).
enum Values {
    Scalars(Vec<f64>),
    Sym2([f64; 3]),
    Sym4([f64; 10]),
    Count(usize),
}

fn field_values(w: &protocol::Config, field: Field) -> Values {
    use Values::*;
    let s = |v: &[f32]| Scalars(v.iter().map(|&x| f64::from(x)).collect());
    let d = f64::from;
    let i = |k: u8| usize::from(k);
    match field {
        Field::Dt => s(&[w.dt_s]),
        Field::Speed => Scalars(vec![wire_speed(&w.limits).0]),
        Field::Accel => s(w.limits.accel_mps2.as_slice()),
        Field::Standoff => s(&w
            .limits
            .standoff
            .map(|x| x.distance_m)
            .into_iter()
            .collect::<Vec<_>>()),
        Field::StandoffEps => s(&w
            .limits
            .standoff
            .map(|x| x.eps)
            .into_iter()
            .collect::<Vec<_>>()),
        Field::Workspace => s(&w.workspace.unwrap_or([0.0, 0.0, 1.0, 1.0])),
        Field::WTrace => s(&[w.w_trace]),
        Field::WControl => s(&[w.w_control]),
        Field::WSmooth => s(&[w.w_smooth]),
        Field::WReverse => s(&[w.w_reverse]),
        Field::ControlEta => match w.control {
            protocol::ControlCost::Norm { eta } => s(&[eta]),
            protocol::ControlCost::Squared => Scalars(Vec::new()),
        },
        Field::SensorRangePeak => s(&[w.sensor.range_peak]),
        Field::SensorRangeShape => s(&[w.sensor.range_shape]),
        Field::SensorBearingPeak => s(&[w.sensor.bearing_peak]),
        Field::SensorBearingShape => s(&[w.sensor.bearing_shape]),
        Field::ProcessNoise => s(&[w.process_noise]),
        Field::Robots => Count(usize::from(w.n_robots)),
        Field::Targets => Count(w.targets.len()),
        Field::TargetMean(k) => s(&w.targets[i(k)].mean),
        Field::TargetCov(k) => Sym4(w.targets[i(k)].cov.map(d)),
        Field::SensingZones => Count(w.sensing_zones.len()),
        Field::SensingMean(k) => s(&w.sensing_zones[i(k)].mean),
        Field::SensingCov(k) => Sym2(w.sensing_zones[i(k)].cov.map(d)),
        Field::SensingRadius(k) => s(&[w.sensing_zones[i(k)].radius_m]),
        Field::SensingEps(k) => s(&[w.sensing_zones[i(k)].eps]),
        Field::CommZones => Count(w.comm_zones.len()),
        Field::CommMean(k) => s(&w.comm_zones[i(k)].mean),
        Field::CommCov(k) => Sym2(w.comm_zones[i(k)].cov.map(d)),
        Field::CommDelta(k) => s(&[w.comm_zones[i(k)].delta]),
        Field::CommEps(k) => s(&[w.comm_zones[i(k)].eps]),
        Field::CommRange => s(&[w.comm_range_m]),
        Field::MinSeparation => s(&[w.min_separation_m]),
        Field::SolverTolerance => s(w.solver.tolerance.as_slice()),
        Field::SolverMaxIterations => Count(usize::from(w.solver.max_iterations)),
        Field::FailsafeAfter => Count(usize::from(w.limits.failsafe.after_ticks)),
    }
}

/// A refused Config: the error's field is out of its documented range, and for the reason
/// given (checked on the wire values, independently of the validation).
fn assert_names_a_bad_field(e: &ConfigError, w: &protocol::Config) {
    let values = field_values(w, e.field);
    let all_finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let ok = match (e.reason, &values) {
        (Reason::NotFinite, Values::Scalars(v)) => !all_finite(v),
        (Reason::NotFinite, Values::Sym2(v)) => !all_finite(v),
        (Reason::NotFinite, Values::Sym4(v)) => !all_finite(v),
        (Reason::NotPositive, Values::Scalars(v)) => all_finite(v) && v[0] <= 0.0,
        (Reason::NotPositive, Values::Count(n)) => *n == 0,
        (Reason::Negative, Values::Scalars(v)) => all_finite(v) && v[0] < 0.0,
        (Reason::OutOfRange, Values::Scalars(v)) => {
            let (lo, hi) = match e.field {
                Field::SensingEps(_) | Field::StandoffEps => (0.0, 0.5),
                Field::CommEps(_) => (0.5, 1.0),
                _ => panic!("OutOfRange for {}", e.field),
            };
            v[0].is_finite() && !(v[0] > lo && v[0] < hi)
        }
        (Reason::Empty, Values::Scalars(v)) => {
            e.field == Field::Workspace && all_finite(v) && (v[0] >= v[2] || v[1] >= v[3])
        }
        (Reason::OverCapacity, Values::Count(n)) => e.field == Field::Robots && *n > MAX_ROBOTS,
        (Reason::TooLarge, Values::Scalars(v)) => over_bound(e.field, v),
        // A field of several values (a covariance, a workspace) is judged value by value: a
        // finite one past the bound may come before a non-finite one.
        (Reason::TooLarge, Values::Sym2(v)) => over_bound(e.field, v),
        (Reason::TooLarge, Values::Sym4(v)) => over_bound(e.field, v),
        (Reason::TooLarge, Values::Count(n)) => match e.field {
            Field::SolverMaxIterations => *n > usize::from(planner::model::bounds::MAX_ITERATIONS),
            Field::FailsafeAfter => *n > usize::from(planner::model::bounds::FAILSAFE_AFTER_TICKS),
            _ => false,
        },
        // Built from the upper triangle, a wire covariance is symmetric by construction.
        (Reason::NotSymmetric, _) => false,
        (Reason::NotPositiveDefinite, Values::Sym2(v)) => {
            all_finite(v) && not_clearly_spd(2, eigen2(&Matrix2::new(v[0], v[1], v[1], v[2])))
        }
        (Reason::NotPositiveDefinite, Values::Sym4(u)) => {
            let m = Matrix4::new(
                u[0], u[1], u[2], u[3], u[1], u[4], u[5], u[6], u[2], u[5], u[7], u[8], u[3], u[6],
                u[8], u[9],
            );
            all_finite(u) && not_clearly_spd(4, eigen4(&m))
        }
        _ => false,
    };
    assert!(
        ok,
        "refused for {e}, but the wire field is {}",
        describe(&values)
    );
}

fn describe(v: &Values) -> String {
    match v {
        Values::Scalars(v) => format!("{v:?}"),
        Values::Sym2(v) => format!("{v:?}"),
        Values::Sym4(v) => format!("{v:?}"),
        Values::Count(n) => format!("{n}"),
    }
}

// ---- target `tick_input` --------------------------------------------------------------------

/// Target `tick_input`: arbitrary bytes as a sequence of TickInput frames into a [`Server`]
/// running a valid preset Config.
///
/// Input: `data[0]`: bit 0 the planner's scalar (0 f32, 1 f64), the rest the preset
/// ([`preset`]). Then up to [`MAX_TICKS_PER_RUN`] records `op, poison, len, payload[len]`:
/// `payload` is the frame's postcard payload (decoded by the real frame parser; a record that
/// is no TickInput is skipped). `op & 3` picks the sequence number relative to the previous
/// record's: 0 newer by `1 + (op >> 2)`, 1 the same (a duplicate), 2 older by `1 + (op >> 2)`,
/// 3 `u32::MAX − (op >> 2)`. `poison` (if bit 7 is set) makes one entry non-finite in the
/// planner-level copy of the input: bits 5–6 the value (NaN, +∞, −∞; 3: the time is NaN),
/// bit 4 the coordinate (x / range or y / bearing), bits 0–3 the entry (robots first, then
/// measurements). The wire itself cannot carry a non-finite number (it is fixed-point), so
/// that copy goes to a twin [`Planner`] directly.
///
/// Properties: no panic; the Server's answer is exactly the predicted one: a stale or
/// duplicate sequence number is refused (StaleSequence, counted in `stale_inputs`) and
/// ignored: the Server's commands stay equal, bit for bit, to those of a shadow planner that
/// never saw it; a wrong robot count or a time that does not advance is InvalidInput; every
/// other tick is served, every command inside the u_max box, one per robot. The twin's
/// outcome is predicted just as exactly (a NaN time is refused; a non-finite position is
/// replaced by the last known one, and is an error only before any is known); a non-finite
/// entry is rejected and counted (`rejected_entries` ≥ 1, the planner's counter grows by the
/// tick's count) and never reaches the filters or the solver: the twin's commands are finite
/// and inside the box and its target estimates stay finite.
pub fn check_tick_input(data: &[u8]) {
    let Some((&head, rest)) = data.split_first() else {
        return;
    };
    if head & 1 == 0 {
        check_tick_input_with::<f32>(head >> 1, rest);
    } else {
        check_tick_input_with::<f64>(head >> 1, rest);
    }
}

/// What a planner is expected to do with one input, from its accepted history.
#[derive(Clone, Copy, Default)]
struct Expect<F> {
    last_seq: Option<u32>,
    last_time: Option<F>,
}

#[derive(Debug, PartialEq)]
enum Outcome {
    Served,
    Stale,
    RobotCount,
    Time,
    NoPosition(u8),
}

impl<F: Real> Expect<F> {
    fn predict(&self, input: &TickInput<F>, n: usize, poisoned_robot: Option<usize>) -> Outcome {
        if self
            .last_seq
            .is_some_and(|l| !planner::tick::seq_is_newer(input.seq, l))
        {
            Outcome::Stale
        } else if input.robots.len() != n {
            Outcome::RobotCount
        } else if !input.time.finite() || self.last_time.is_some_and(|t| input.time <= t) {
            Outcome::Time
        } else if let Some(r) = poisoned_robot.filter(|_| self.last_seq.is_none()) {
            Outcome::NoPosition(r as u8)
        } else {
            Outcome::Served
        }
    }

    fn accept(&mut self, input: &TickInput<F>) {
        self.last_seq = Some(input.seq);
        self.last_time = Some(input.time);
    }
}

fn outcome<F>(r: &Result<TickOutput<F>, TickError>) -> Outcome {
    match r {
        Ok(_) => Outcome::Served,
        Err(TickError::Stale { .. }) => Outcome::Stale,
        Err(TickError::RobotCount { .. }) => Outcome::RobotCount,
        Err(TickError::Time) => Outcome::Time,
        Err(TickError::NoPosition { robot }) => Outcome::NoPosition(*robot),
    }
}

/// The payload as a TickInput frame with sequence number `seq`, through the real parser.
fn parse_tick_input(seq: u32, payload: &[u8]) -> Option<(Header, protocol::TickInput)> {
    let mut raw = [0u8; MAX_RAW_LEN];
    raw[0] = (PROTOCOL_VERSION << 4) | Kind::TickInput.code();
    // The sequence number as a postcard varint.
    let mut n = 1;
    let mut s = seq;
    loop {
        let byte = (s & 0x7F) as u8;
        s >>= 7;
        raw[n] = if s == 0 { byte } else { byte | 0x80 };
        n += 1;
        if s == 0 {
            break;
        }
    }
    let body = raw.get_mut(n..n + payload.len())?;
    body.copy_from_slice(payload);
    n += payload.len();
    // The auth trailer: host → planner, counter 1, a tag nobody checks (parse_frame).
    raw.get_mut(n..n + 10)?
        .copy_from_slice(&[0, 1, 0, 0, 0, 0, 0, 0, 0, 0]);
    n += 10;
    let crc = FRAME_CRC.checksum(&raw[..n]).to_le_bytes();
    raw.get_mut(n..n + 4)?.copy_from_slice(&crc);
    n += 4;
    let mut cobs = [0u8; cobs_max_len(MAX_RAW_LEN)];
    let len = cobs_encode(&raw[..n], &mut cobs)?;
    match parse_frame(&mut cobs[..len]) {
        Ok(protocol::frame::ParsedFrame {
            header,
            message: Message::TickInput(t),
            ..
        }) => {
            assert_eq!(header.seq, seq, "the header's sequence number");
            Some((header, t))
        }
        _ => None,
    }
}

/// Makes one entry of `input` non-finite as `poison` says; returns (robot poisoned,
/// entries poisoned).
fn poison<F: Real>(input: &mut TickInput<F>, poison: u8) -> (Option<usize>, u16) {
    if poison & 0x80 == 0 {
        return (None, 0);
    }
    let value = match (poison >> 5) & 3 {
        0 => F::lit(f64::NAN),
        1 => F::lit(f64::INFINITY),
        2 => F::lit(f64::NEG_INFINITY),
        _ => {
            input.time = F::lit(f64::NAN);
            return (None, 0);
        }
    };
    let coord = usize::from((poison >> 4) & 1);
    let entry = usize::from(poison & 0x0F);
    let robots = input.robots.len();
    if let Some(r) = input.robots.get_mut(entry) {
        r.position[coord] = value;
        (Some(entry), 1)
    } else if let Some(m) = input.measurements.get_mut(entry - robots) {
        if coord == 0 {
            m.range = value;
        } else {
            m.bearing = value;
        }
        (None, 1)
    } else {
        (None, 0)
    }
}

/// The postcard payload of a TickInput frame (what a `tick_input` record carries).
pub fn tick_payload(t: &protocol::TickInput) -> Vec<u8> {
    let mut buf = [0u8; protocol::MAX_FRAME_LEN];
    let key = protocol::auth::FrameKey::new(&protocol::Key::INSECURE);
    let msg = Message::TickInput(t.clone());
    let n = protocol::encode_signed(&msg, 0, &key, 0, 1, &mut buf)
        .expect("a consistent TickInput encodes");
    let raw = protocol::frame::cobs_decode_in_place(&mut buf[..n - 1]).expect("valid COBS");
    // Tag, the 1-byte varint of seq 0, payload, link_id, 1-byte counter, tag, CRC.
    buf[2..raw - 4 - 8 - 2].to_vec()
}

/// One `tick_input` record: `op`, `poison`, the payload's length (at most 255 bytes are
/// used) and the payload.
pub fn tick_record(op: u8, poison: u8, t: &protocol::TickInput) -> Vec<u8> {
    let payload = tick_payload(t);
    let mut r = vec![op, poison, payload.len().min(255) as u8];
    r.extend_from_slice(&payload);
    r
}

/// A TickInput for preset `p` at tick `k`: its robots on a line, every robot measuring every
/// target (what a seed of the `tick_input` target holds).
pub fn preset_tick(p: u8, k: u32) -> protocol::TickInput {
    let c = preset(p);
    line_tick(usize::from(c.n_robots), c.targets.len(), 100 * k)
}

fn wire_commands<F: Real>(out: &TickOutput<F>) -> Vec<[i16; 2]> {
    out.commands
        .iter()
        .map(|c| {
            [
                mm_s_from_mps(c[0].to_f64() as f32),
                mm_s_from_mps(c[1].to_f64() as f32),
            ]
        })
        .collect()
}

fn check_tick_input_with<F: Kernel>(preset_index: u8, mut rest: &[u8]) {
    let wire_cfg = preset(preset_index);
    let cfg = parse_config::<F>(&wire_cfg).expect("the preset is valid");
    let n = cfg.n_robots;
    let mut server = Server::<F>::new();
    let ack = send_config_bytes(&mut server, &config_bytes(&wire_cfg));
    assert!(matches!(ack, Some(Message::ConfigAck(_))), "{ack:?}");
    // Gets every clean input the Server serves, and nothing else.
    let mut shadow = Planner::new(cfg.clone()).expect("valid");
    // Gets every input, one entry poisoned as the record says.
    let mut twin = Planner::new(cfg.clone()).expect("valid");
    let (mut server_expect, mut twin_expect) = (Expect::<F>::default(), Expect::<F>::default());
    let mut seq: u32 = 0;

    for _ in 0..MAX_TICKS_PER_RUN {
        let &[op, poison_byte, len, ref tail @ ..] = rest else {
            break;
        };
        let len = usize::from(len).min(tail.len());
        let (payload, tail) = tail.split_at(len);
        rest = tail;
        let step = 1 + u32::from(op >> 2);
        seq = match op & 3 {
            0 => seq.wrapping_add(step),
            1 => seq,
            2 => seq.wrapping_sub(step),
            _ => u32::MAX - u32::from(op >> 2),
        };
        let Some((header, wire)) = parse_tick_input(seq, payload) else {
            continue;
        };

        // The Server, through its wire entry point.
        let clean = parse_tick::<F>(seq, &wire);
        let want = server_expect.predict(&clean, n, None);
        let stats = server.planner().expect("configured").stats();
        let msg = Message::TickInput(wire.clone());
        let reply = server.handle(&header, &msg, &mut NoClock);
        let after = server.planner().expect("configured").stats();
        match (&want, &reply) {
            (Outcome::Served, Some(Message::TickOutput(out))) => {
                assert_wire_commands_in_box(out, n, &wire_cfg.limits);
                assert_eq!(after.ticks, stats.ticks + 1);
                server_expect.accept(&clean);
                let mirror = shadow
                    .tick(&clean)
                    .expect("the shadow serves the same tick");
                assert_eq!(
                    wire_commands(&mirror),
                    out.commands.iter().map(|c| c.vel_mm_s).collect::<Vec<_>>(),
                    "a refused input changed the Server's state"
                );
            }
            (Outcome::Stale, Some(Message::Nack(nack))) => {
                assert_eq!(nack.code, NackCode::StaleSequence, "{nack:?}");
                assert_eq!(
                    after.stale_inputs,
                    stats.stale_inputs + 1,
                    "stale input not counted"
                );
                assert_eq!(after.ticks, stats.ticks, "a stale input was ticked");
            }
            (Outcome::RobotCount | Outcome::Time, Some(Message::Nack(nack))) => {
                assert_eq!(nack.code, NackCode::InvalidInput, "{want:?}: {nack:?}");
                assert_eq!(after.ticks, stats.ticks, "a refused input was ticked");
            }
            _ => panic!("seq {seq}: expected {want:?}, the Server answered {reply:?}"),
        }

        // The twin, with one entry non-finite.
        let mut input = clean;
        let (poisoned_robot, poisoned) = poison(&mut input, poison_byte);
        let want = twin_expect.predict(&input, n, poisoned_robot);
        let before = twin.stats();
        let result = twin.tick(&input);
        assert_eq!(outcome(&result), want, "twin, seq {seq}");
        let after = twin.stats();
        match result {
            Ok(out) => {
                twin_expect.accept(&input);
                assert_eq!(out.seq, seq);
                assert_commands_in_box(&out, n, &cfg.limits);
                assert!(
                    out.rejected_entries >= poisoned,
                    "a non-finite entry was not rejected: {} rejected",
                    out.rejected_entries
                );
                assert_eq!(
                    after.rejected_entries,
                    before.rejected_entries + u32::from(out.rejected_entries),
                    "rejected entries not counted"
                );
                for f in twin.filters() {
                    let finite = f.mean.iter().chain(f.cov.iter()).all(|v| v.finite());
                    assert!(finite, "a target estimate became non-finite: {f:?}");
                }
            }
            Err(TickError::Stale { .. }) => {
                assert_eq!(after.stale_inputs, before.stale_inputs + 1);
            }
            Err(_) => assert_eq!(after.ticks, before.ticks),
        }
    }
}
