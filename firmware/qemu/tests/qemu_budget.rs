//! The tick's work budget on the firmware under QEMU: at full capacity (16 robots, 8 targets,
//! 4 + 4 zones) every tick's instructions stay within its work units times
//! `planner::solver::INSTRUCTIONS_PER_UNIT`, and within the budget's bound; cold ticks (a
//! Config before each) and warm ones (a closed loop after one Config).
//!
//! Instructions are the firmware's SysTick cost × 40 (`-icount shift=0`, checked by
//! `qemu_session`'s calibration test), so every figure here is a count, repeatable from boot
//! to boot. The work units of each tick come from the host's f32 planner replaying the same
//! wire frames (the units are not on the wire); the ratio of instructions to units is taken on
//! the ticks where the host's iterations and status are the firmware's (the two solved alike),
//! at least two thirds of them. (The MCU's and the host's f32 arithmetic can part: see
//! `qemu_session`.)
#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: counts below u32, f64 positions rounded to f32 as on the wire"
)]

use embedded_io_adapters::std::FromStd;
use nalgebra::Vector2;
use planner::model::{Config, RobotLimits};
use planner::serve::{NoClock, Server};
use planner::solver::{WorkBudget, INSTRUCTIONS_PER_UNIT};
use planner::wire::emit_config;
use protocol::units::mps_from_mm_s;
use protocol::{
    ConfigSplitter, Header, Hello, Key, LinkAuth, Message, Role, TickOutput, Transport,
};
use qemu_link::{QemuLink, INSTRUCTIONS_PER_COST_COUNT};
use vigil_test_support::scenario::{mission, wire_input, Circle, Size};

/// Cold ticks (each after its own Config) and warm ones (one Config, then a closed loop).
const COLD_TICKS: u32 = 6;
const WARM_TICKS: u32 = 12;

fn header(msg: &Message, seq: u32) -> Header {
    Header {
        version: protocol::PROTOCOL_VERSION,
        kind: msg.kind(),
        seq,
    }
}

/// Sends `msg` to both the firmware and the host's f32 server, returns both answers (the
/// firmware's within the link's timeout).
struct Pair {
    fw: Transport<FromStd<QemuLink>>,
    host: Server<f32>,
    seq: u32,
}

impl Pair {
    fn send(&mut self, msg: &Message) -> Option<Message> {
        self.seq += 1;
        self.fw.send(self.seq, msg).unwrap();
        self.host.handle(&header(msg, self.seq), msg, &mut NoClock)
    }

    fn recv(&mut self) -> Message {
        let (h, m) = self.fw.recv().expect("an answer from the firmware");
        assert_eq!(h.seq, self.seq, "the answer echoes the request's seq");
        m
    }

    fn configure(&mut self, cfg: &Config<f64>) {
        let wire = emit_config(cfg).unwrap();
        let mut host_answer = None;
        for part in ConfigSplitter::new(&wire).unwrap() {
            host_answer = self.send(&part);
        }
        assert!(matches!(host_answer, Some(Message::ConfigAck(_))));
        let m = self.recv();
        assert!(matches!(m, Message::ConfigAck(_)), "{m:?}");
    }

    /// One tick on both; the firmware's output, its instructions, the host's work units and
    /// whether the host's solve ended like the firmware's.
    fn tick(&mut self, input: protocol::TickInput) -> (TickOutput, u64, u32, bool) {
        let msg = Message::TickInput(input);
        let host = self.send(&msg);
        let Some(Message::TickOutput(host_out)) = host else {
            panic!("host: {host:?}")
        };
        let Message::TickOutput(fw_out) = self.recv() else {
            panic!("firmware: no TickOutput")
        };
        let same = (fw_out.telemetry.status, fw_out.telemetry.iterations)
            == (host_out.telemetry.status, host_out.telemetry.iterations);
        if !same {
            println!(
                "host f32: {:?} {} iterations",
                host_out.telemetry.status, host_out.telemetry.iterations
            );
        }
        let work = self
            .host
            .planner()
            .map(|p| p.stats().last_work)
            .expect("a tick was run");
        let instructions = u64::from(fw_out.telemetry.cost) * INSTRUCTIONS_PER_COST_COUNT;
        (fw_out, instructions, work, same)
    }
}

fn step(robots: &mut [Vector2<f64>], out: &TickOutput, dt: f64) {
    for (r, c) in robots.iter_mut().zip(&out.commands) {
        let v = c.vel_mm_s.map(mps_from_mm_s);
        *r += Vector2::new(f64::from(v[0]), f64::from(v[1])) * dt;
    }
}

/// The full-capacity mission (`mission(Size(16, 8, 4, 4), 1)`) with `limits`, on the firmware
/// and the host's f32 planner: cold ticks (a Config before each), then a closed loop, each
/// robot reporting the velocity it was last commanded. Asserts that every tick keeps to its
/// budget's units, that at least two thirds of the ticks solved alike on the host, and that
/// the worst instructions per unit of those is ≤ `INSTRUCTIONS_PER_UNIT`, so that every tick is
/// within `INSTRUCTIONS_PER_UNIT` × its budget.
fn full_capacity_keeps_its_bound(what: &str, limits: RobotLimits<f64>) {
    let Some(elf) = qemu_link::firmware_for_test("the work-budget test") else {
        return;
    };
    let (mut cfg, robots0, circles): (Config<f64>, Vec<Vector2<f64>>, Vec<Circle>) =
        mission(Size(16, 8, 4, 4), 1);
    cfg.limits = limits;
    let budget = WorkBudget::for_tick(cfg.dt as f32, planner::solver::REFERENCE_INSTRUCTIONS_PER_S);
    let mut link = QemuLink::boot(&elf).expect("boot QEMU");
    link.set_read_timeout(std::time::Duration::from_secs(60));
    let mut pair = Pair {
        fw: Transport::new(
            FromStd::new(link),
            LinkAuth::new(Role::Host, &Key::INSECURE),
        ),
        host: Server::new(),
        seq: 0,
    };
    let hello = Message::Hello(Hello::new([0x42; 16]));
    assert!(matches!(pair.send(&hello), Some(Message::HelloAck(_))));
    assert!(matches!(pair.recv(), Message::HelloAck(_)));

    // The robots report the velocity they were last commanded (zero at first).
    let input = |k: u32, robots: &[Vector2<f64>], last: Option<&TickOutput>| {
        let mut input = wire_input(k, cfg.dt, robots, &circles);
        if let Some(out) = last {
            for (r, c) in input.robots.iter_mut().zip(&out.commands) {
                r.vel_mm_s = c.vel_mm_s;
            }
        }
        input
    };
    let mut rows = Vec::new();
    let mut robots = robots0.clone();
    let mut last: Option<TickOutput> = None;
    for k in 0..COLD_TICKS {
        pair.configure(&cfg);
        let (out, instructions, work, same) = pair.tick(input(k, &robots, last.as_ref()));
        step(&mut robots, &out, cfg.dt);
        last = Some(out.clone());
        rows.push(("cold", k, out, instructions, work, same));
    }
    pair.configure(&cfg);
    let mut robots = robots0;
    let mut last: Option<TickOutput> = None;
    for k in 0..WARM_TICKS {
        let (out, instructions, work, same) = pair.tick(input(k, &robots, last.as_ref()));
        step(&mut robots, &out, cfg.dt);
        last = Some(out.clone());
        rows.push(("warm", k, out, instructions, work, same));
    }

    let mut worst_ratio = 0.0f64;
    let mut max_instructions = 0u64;
    let mut matched = 0;
    for (kind, k, out, instructions, work, same) in &rows {
        let ratio = *instructions as f64 / f64::from(*work);
        println!(
            "{what}, {kind} tick {k}: {:?}, {} iterations, {work} units (budget {}), \
             {instructions} instructions, {ratio:.1} per unit{}",
            out.telemetry.status,
            out.telemetry.iterations,
            budget.units,
            if *same {
                ""
            } else {
                " (the host's solve differs)"
            }
        );
        if *same {
            matched += 1;
            worst_ratio = worst_ratio.max(ratio);
        }
        max_instructions = max_instructions.max(*instructions);
        assert!(
            *work <= budget.units,
            "{kind} tick {k}: {work} units over the budget"
        );
    }
    assert!(
        3 * matched >= 2 * rows.len(),
        "only {matched} of {} ticks solved alike on the host",
        rows.len()
    );
    let bound = u64::from(budget.units) * u64::from(INSTRUCTIONS_PER_UNIT);
    println!(
        "{what}: full capacity, dt {} s at {} instructions/s: budget {} units; worst \
         {worst_ratio:.1} instructions per unit (INSTRUCTIONS_PER_UNIT {INSTRUCTIONS_PER_UNIT}); \
         max {max_instructions} instructions per tick, bound {bound}",
        cfg.dt,
        planner::solver::REFERENCE_INSTRUCTIONS_PER_S,
        budget.units
    );
    assert!(
        worst_ratio <= f64::from(INSTRUCTIONS_PER_UNIT),
        "{what}: {worst_ratio:.1} instructions per unit, over INSTRUCTIONS_PER_UNIT"
    );
    assert!(max_instructions <= bound);
}

/// Under the paper's limits (the box, no acceleration bound, no standoff).
#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn full_capacity_ticks_stay_within_their_work_budget_in_instructions() {
    full_capacity_keeps_its_bound("paper limits", RobotLimits::paper(1.0));
}

/// Under the flyable limits: the norm speed bound, the acceleration bound, 128 braking-aware
/// standoffs and the barrier form of every zone constraint (docs/PERFORMANCE.md, "The work
/// budget").
#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn full_capacity_ticks_with_the_flyable_limits_stay_within_their_work_budget() {
    full_capacity_keeps_its_bound("flyable limits", RobotLimits::flyable());
}
