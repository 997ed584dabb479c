//! The firmware image under QEMU: Hello, a Config transfer and a closed loop of ticks over the
//! emulated UART; cost determinism across boots; agreement with the host's f64 planner; the
//! image's flash, RAM, stack and tick-cost budgets.
//!
//! Needs `qemu-system-arm`. Without it the tests are ignored (`cfg(qemu_missing)`, set by
//! build.rs), unless `CI` is set, in which case they run and fail.
#![allow(
    clippy::cast_possible_truncation,
    reason = "the firmware is f32: host values are rounded to compare; percentile ranks and cycle budgets are small"
)]

use std::path::PathBuf;
use std::time::Instant;

use embedded_io_adapters::std::FromStd;
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use object::{Object, ObjectSection, ObjectSymbol};
use planner::model::{CommZone, Config, SensingZone, TargetPrior};
use planner::solver::Status as SolverStatus;
use planner::tick::{Planner, TickStatus};
use planner::wire::{emit_config, parse_config, parse_tick};
use protocol::auth::key_record;
use protocol::units::mps_from_mm_s;
use protocol::{
    ConfigSplitter, Hello, Key, LinkAuth, Message, Role, Status, TickInput, TickOutput, Transport,
    PROTOCOL_VERSION,
};
use qemu_link::{program_path, QemuLink};
use vigil_test_support::scenario::{wire_input, Circle};

/// Ticks in the closed loop.
const TICKS: u32 = 60;
/// Largest difference allowed between the firmware's (f32, quantised to mm/s) and the host's
/// (f64) command components, m/s.
const COMMAND_TOLERANCE: f32 = 1e-2;
/// Where the f32 and f64 planners end in different local minima, the f32 (firmware) one's
/// objective may exceed the f64 one's by at most this fraction.
const OBJECTIVE_SLACK: f64 = 1e-4;

/// A `pub const NAME: u32` of the firmware crate, read from firmware/mcu/src/lib.rs (the
/// firmware builds only for the MCU target, so the test cannot link it). `N * 1024` is
/// understood.
fn firmware_const(name: &str) -> u64 {
    let src = std::fs::read_to_string(qemu_link::firmware_dir().join("src/lib.rs")).unwrap();
    let prefix = format!("pub const {name}: u32 = ");
    let value = src
        .lines()
        .find_map(|l| l.strip_prefix(prefix.as_str()))
        .unwrap_or_else(|| panic!("{name} in firmware/mcu/src/lib.rs"))
        .trim_end_matches(';')
        .replace('_', "");
    value
        .split(" * ")
        .map(|f| f.trim().parse::<u64>().unwrap())
        .product()
}

/// The image, built once per test binary (see `qemu_link::firmware_for_test`).
fn firmware() -> Option<PathBuf> {
    qemu_link::firmware_for_test("the firmware under QEMU")
}

/// The 4-robot, 2-target, 1-sensing-zone, 1-comm-zone mission of the planner's benchmarks
/// (`vigil_test_support::scenario`, size 4r-2t-1s-1c), with fixed zone covariances.
fn mission() -> (Config<f64>, Vec<Vector2<f64>>, Vec<Circle>) {
    use std::f64::consts::TAU;
    let m = 4;
    let mut cfg = Config::<f64>::new(m, 0.1, 1.0);
    cfg.w_control = 2e-3;
    cfg.comm_range = 6.0;
    cfg.min_separation = 0.3;
    cfg.process_noise = 0.01;
    let mut circles = Vec::new();
    for j in 0..2 {
        let a = TAU * j as f64 / 2.0;
        let centre = Vector2::new(4.0 * a.cos(), 4.0 * a.sin());
        circles.push((centre, 1.5, 0.4));
        cfg.targets
            .push(TargetPrior {
                mean: Vector4::new(centre.x + 1.5, centre.y, 0.0, 0.6),
                cov: Matrix4::identity() * 0.5,
            })
            .unwrap();
    }
    cfg.sensing_zones
        .push(SensingZone {
            mean: Vector2::new(0.0, 6.5),
            cov: Matrix2::identity() * 0.1,
            radius: 0.8,
            eps: 0.1,
        })
        .unwrap();
    cfg.comm_zones
        .push(CommZone {
            mean: Vector2::new(0.0, 8.0),
            cov: Matrix2::identity() * 0.15,
            delta: 0.5,
            eps: 0.9,
        })
        .unwrap();
    let robots = (0..m)
        .map(|i| {
            let a = TAU * i as f64 / m as f64;
            Vector2::new(2.0 * a.cos(), 2.0 * a.sin())
        })
        .collect();
    (cfg, robots, circles)
}

/// What one boot saw.
struct Session {
    inputs: Vec<(u32, TickInput)>,
    outputs: Vec<TickOutput>,
    /// Stack bytes used (high-water mark) while booting and answering Hello, while applying
    /// the Config, and over all ticks.
    stack_hello: u64,
    stack_config: u64,
    stack_tick: u64,
}

impl Session {
    fn stack_peak(&self) -> u64 {
        self.stack_hello.max(self.stack_config).max(self.stack_tick)
    }
}

/// The team key the tests provision under QEMU (its key record loaded at the key address).
const TEAM: Key = Key([0xC3; 32]);

fn seq_of(k: u32) -> u32 {
    1000 + k
}

/// Boots the image and runs Hello, the Config transfer and the closed loop: targets circle
/// counter-clockwise, robots move by the commands the firmware returns, every robot measures
/// every target (noise-free range and bearing, quantised as on the wire).
fn session(elf: &std::path::Path) -> Session {
    let (cfg, mut robots, circles) = mission();
    let link = QemuLink::boot_keyed(elf, Some(&key_record(&TEAM))).expect("boot QEMU");
    let mut t = Transport::new(FromStd::new(link), LinkAuth::new(Role::Host, &TEAM));

    t.send(1, &Message::Hello(Hello::new([0x3C; 16]))).unwrap();
    let (h, m) = t.recv().expect("HelloAck");
    assert_eq!(h.seq, 1);
    match m {
        Message::HelloAck(a) => assert_eq!(a.protocol_version, PROTOCOL_VERSION),
        other => panic!("expected HelloAck, got {other:?}"),
    }

    let wire = emit_config(&cfg).unwrap();
    let mut seq = 1;
    for part in ConfigSplitter::new(&wire).unwrap() {
        seq += 1;
        t.send(seq, &part).unwrap();
    }
    let (h, m) = t.recv().expect("ConfigAck");
    assert_eq!(h.seq, seq, "the ConfigAck answers the last chunk");
    assert!(
        matches!(m, Message::ConfigAck(_)),
        "expected ConfigAck, got {m:?}"
    );

    let mut inputs = Vec::new();
    let mut outputs = Vec::new();
    for k in 0..TICKS {
        let input = wire_input(k, cfg.dt, &robots, &circles);
        let s = seq_of(k);
        t.send(s, &Message::TickInput(input.clone())).unwrap();
        let (h, m) = t
            .recv()
            .unwrap_or_else(|e| panic!("tick {k}: no TickOutput: {e}"));
        assert_eq!(h.seq, s, "tick {k}: the answer echoes the sequence number");
        let Message::TickOutput(out) = m else {
            panic!("tick {k}: expected TickOutput, got {m:?}")
        };
        assert_eq!(
            out.commands.len(),
            robots.len(),
            "tick {k}: one command per robot"
        );
        for (r, c) in robots.iter_mut().zip(&out.commands) {
            let v = c.vel_mm_s.map(mps_from_mm_s);
            assert!(v.iter().all(|x| x.is_finite()), "tick {k}: {v:?}");
            // Per-axis bound |u_x|, |u_y| ≤ u_max; mm/s rounding is toward zero.
            assert!(
                v.iter()
                    .all(|x| x.abs() <= cfg.limits.speed.per_axis() as f32),
                "tick {k}: {v:?} m/s over u_max"
            );
            *r += Vector2::new(f64::from(v[0]), f64::from(v[1])) * cfg.dt;
        }
        assert!(out.telemetry.objective.is_finite(), "tick {k}");
        assert_eq!(out.telemetry.trace.len(), 2, "tick {k}");
        assert!(
            out.telemetry.trace.iter().all(|x| x.is_finite()),
            "tick {k}"
        );
        assert!(
            out.telemetry.cost > 0,
            "tick {k}: the SysTick cost clock runs"
        );
        inputs.push((s, input));
        outputs.push(out);
    }

    // Each reply is followed by the firmware's stack report for the request it answered
    // (firmware::STACK_REPORT_PREFIX); give the console reader a moment to see the last one.
    let link = t.into_inner().into_inner();
    let replies = 2 + TICKS as usize;
    let mut stack = Vec::new();
    for _ in 0..100 {
        stack = link
            .console()
            .iter()
            .filter_map(|l| l.strip_prefix("stack: reply "))
            .filter_map(|v| {
                let (n, used) = v.split_once(" used ")?;
                Some((n.parse::<usize>().ok()?, used.trim().parse::<u64>().ok()?))
            })
            .collect::<Vec<_>>();
        if stack.len() >= replies {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert_eq!(
        stack.iter().map(|(n, _)| *n).collect::<Vec<_>>(),
        (0..replies).collect::<Vec<_>>(),
        "one stack report per reply; console: {:#?}",
        link.console()
    );
    let used: Vec<u64> = stack.into_iter().map(|(_, b)| b).collect();
    Session {
        inputs,
        outputs,
        stack_hello: used[0],
        stack_config: used[1],
        stack_tick: used[2..].iter().copied().max().unwrap_or(0),
    }
}

fn percentile(sorted: &[u32], p: f64) -> u32 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn the_image_serves_a_closed_loop_deterministically_and_agrees_with_the_host() {
    let Some(elf) = firmware() else { return };
    let started = Instant::now();
    let a = session(&elf);
    let b = session(&elf);
    let wall = started.elapsed();

    // Same inputs, same costs: the closed loop itself repeats only if the commands do.
    assert_eq!(
        a.inputs
            .iter()
            .map(|(s, i)| (*s, i.clone()))
            .collect::<Vec<_>>(),
        b.inputs
            .iter()
            .map(|(s, i)| (*s, i.clone()))
            .collect::<Vec<_>>(),
        "the two boots saw different inputs"
    );
    let costs_a: Vec<u32> = a.outputs.iter().map(|o| o.telemetry.cost).collect();
    let costs_b: Vec<u32> = b.outputs.iter().map(|o| o.telemetry.cost).collect();
    assert_eq!(costs_a, costs_b, "SysTick cost differs between two boots");
    assert_eq!(
        (a.stack_hello, a.stack_config, a.stack_tick),
        (b.stack_hello, b.stack_config, b.stack_tick),
        "stack use differs between boots"
    );

    // The host's f64 planner on the same wire inputs. The problem is non-convex: with
    // estimates that agree to micrometres, the firmware's f32 solve can end in another local
    // minimum than the f64 one (so can the host's own f32 build, compiled for another CPU:
    // on this mission all three agree to 2e-3 m/s until tick 21, where the firmware's answer
    // is a minimum 0.75 % lower). They agree until the first such tick, which comes no
    // earlier than a third of the way in, and there the firmware's answer is at least as good
    // (its objective within OBJECTIVE_SLACK of the f64 one's, or lower). From then on each
    // warm-starts from its own answer, in its own basin, and the two are not compared.
    let wire = emit_config(&mission().0).unwrap();
    let mut host = Planner::<f64>::new(parse_config::<f64>(&wire).unwrap()).unwrap();
    let mut worst = 0.0f32;
    let mut parted: Option<usize> = None;
    for (k, ((seq, input), fw)) in a.inputs.iter().zip(&a.outputs).enumerate() {
        let out = host.tick(&parse_tick::<f64>(*seq, input)).unwrap();
        if parted.is_some() {
            break;
        }
        let status = match out.status {
            TickStatus::Planned(SolverStatus::Solved) => Status::Solved,
            TickStatus::Planned(SolverStatus::IterationLimit) => Status::IterationLimit,
            TickStatus::Planned(SolverStatus::Infeasible) => Status::Infeasible,
            TickStatus::Planned(SolverStatus::Stalled) => Status::Stalled,
            TickStatus::Planned(SolverStatus::BudgetExhausted) => Status::BudgetExhausted,
            TickStatus::Planned(SolverStatus::NumericalFault) | TickStatus::SolverFault => {
                Status::NumericalFault
            }
        };
        assert_eq!(fw.telemetry.status, status, "tick {k}: status");
        let mut agrees = true;
        for (c, h) in fw.commands.iter().zip(&out.commands) {
            for (&fw_mm_s, &host_mps) in c.vel_mm_s.iter().zip(h) {
                let diff = (mps_from_mm_s(fw_mm_s) - host_mps as f32).abs();
                if diff <= COMMAND_TOLERANCE {
                    worst = worst.max(diff);
                } else {
                    agrees = false;
                }
            }
        }
        if !agrees {
            parted = Some(k);
            let (f64_obj, f32_obj) = (out.objective, f64::from(fw.telemetry.objective));
            assert!(
                f32_obj <= f64_obj + OBJECTIVE_SLACK * f64_obj.abs(),
                "tick {k}: the firmware's command is another local minimum, and a worse one: \
                 objective {f32_obj} against the f64 planner's {f64_obj}"
            );
            assert!(
                k * 3 >= a.inputs.len(),
                "the f32 and f64 planners parted into different local minima at tick {k}"
            );
        }
    }
    let parted_at = parted.map_or("never".to_string(), |k| format!("at tick {k}"));

    let mut sorted = costs_a.clone();
    sorted.sort_unstable();
    let (p50, max) = (percentile(&sorted, 0.5), *sorted.last().unwrap());
    let budget = firmware_const("TICK_BUDGET_CYCLES") as u32;
    let iters: Vec<u16> = a.outputs.iter().map(|o| o.telemetry.iterations).collect();
    println!(
        "ticks {TICKS}; SysTick counts per tick p50 {p50}, max {max} (budget {budget}); \
         iterations {iters:?}; stack bytes: Hello {}, Config {}, ticks {}; \
         worst |u_fw - u_host| {worst:.4} m/s until the two precisions part into different \
         local minima ({parted_at}); two boots {:.1} s",
        a.stack_hello,
        a.stack_config,
        a.stack_tick,
        wall.as_secs_f64()
    );
    println!("costs {costs_a:?}");
    assert!(
        max <= budget,
        "a tick took {max} SysTick counts, over the budget {budget}"
    );

    let sizes = Sizes::of(&elf);
    let ram = sizes.static_ram + a.stack_peak();
    let (ceiling, target) = (
        firmware_const("RAM_CEILING_BYTES"),
        firmware_const("RAM_TARGET_BYTES"),
    );
    println!(
        "RAM: static {} + stack {} = {ram} bytes (ceiling {ceiling}, target {target}{})",
        sizes.static_ram,
        a.stack_peak(),
        if ram > target { ": NOT MET" } else { ": met" }
    );
    assert!(ram <= ceiling, "RAM {ram} bytes over the ceiling {ceiling}");
}

/// Section sizes of the image.
struct Sizes {
    /// .vector_table + .text + .rodata + .data
    flash: u64,
    /// .data + .bss + .uninit
    static_ram: u64,
    symbols: Vec<String>,
}

impl Sizes {
    fn of(elf: &std::path::Path) -> Self {
        let data = std::fs::read(elf).unwrap();
        let file = object::File::parse(&*data).unwrap();
        let size = |name: &str| file.section_by_name(name).map_or(0, |s| s.size());
        Sizes {
            flash: size(".vector_table") + size(".text") + size(".rodata") + size(".data"),
            static_ram: size(".data") + size(".bss") + size(".uninit"),
            symbols: file
                .symbols()
                .filter_map(|s| s.name().ok().map(str::to_owned))
                .collect(),
        }
    }
}

#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn the_image_stays_under_its_flash_ceiling_without_a_heap() {
    let Some(elf) = firmware() else { return };
    let sizes = Sizes::of(&elf);
    let (ceiling, target) = (
        firmware_const("FLASH_CEILING_BYTES"),
        firmware_const("FLASH_TARGET_BYTES"),
    );
    println!(
        "flash (.vector_table + .text + .rodata + .data) {} bytes (ceiling {ceiling}, target \
         {target}{}); static RAM (.data + .bss + .uninit) {} bytes",
        sizes.flash,
        if sizes.flash > target {
            ": NOT MET"
        } else {
            ": met"
        },
        sizes.static_ram
    );
    let allocator: Vec<&String> = sizes
        .symbols
        .iter()
        .filter(|s| {
            [
                "__rust_alloc",
                "__rg_alloc",
                "__rdl_alloc",
                "__rust_no_alloc_shim",
            ]
            .iter()
            .any(|a| s.contains(a))
        })
        .collect();
    assert!(
        allocator.is_empty(),
        "an allocator is linked: {allocator:?}"
    );
    assert!(
        sizes.symbols.iter().any(|s| s == "__sheap"),
        "the symbol table was read (the stack-painting symbol is there)"
    );
    assert!(
        sizes.flash <= ceiling,
        "flash {} bytes over the ceiling {ceiling}",
        sizes.flash
    );
}

/// The footprint targets of a small Cortex-M4F part (issue #5): 64 KiB of flash and 32 KiB of
/// RAM (static data and the painted stack peak over Hello, the Config transfer and the closed
/// loop), at the default capacities, with no heap (checked by the ceiling test).
#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn the_image_meets_the_64_kib_flash_and_32_kib_ram_targets() {
    let Some(elf) = firmware() else { return };
    let sizes = Sizes::of(&elf);
    let ram = sizes.static_ram + session(&elf).stack_peak();
    let flash_target = firmware_const("FLASH_TARGET_BYTES");
    let ram_target = firmware_const("RAM_TARGET_BYTES");
    assert!(
        sizes.flash <= flash_target,
        "flash {} bytes over {flash_target}",
        sizes.flash
    );
    assert!(ram <= ram_target, "RAM {ram} bytes over {ram_target}");
}

/// `src/bin/calibrate.rs` times loops of known length: under `-icount shift=0` one SysTick
/// count is 40 instructions (1 ns per instruction, SysTick at the 25 MHz core clock), which is
/// what `Telemetry.cost` means under QEMU.
#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn a_systick_count_is_forty_instructions_under_qemu() {
    let Some(elf) = firmware() else { return };
    let mut link = QemuLink::boot(&program_path(&elf, "calibrate")).expect("boot QEMU");
    let status = link
        .wait_exit(std::time::Duration::from_secs(30))
        .expect("calibrate exits");
    assert!(
        status.success(),
        "calibrate: {status}; {:#?}",
        link.console()
    );
    let results: Vec<(u64, u64)> = link
        .console()
        .iter()
        .filter_map(|l| l.strip_prefix("calibrate: "))
        .filter_map(|l| {
            let (n, c) = l.split_once(" instructions -> ")?;
            Some((n.parse().ok()?, c.strip_suffix(" counts")?.parse().ok()?))
        })
        .collect();
    // The last loop (800 M instructions, 20 M counts) outlasts the 24-bit counter: its count
    // is right only if the wraps are counted.
    assert_eq!(results.len(), 4, "{:#?}", link.console());
    for (instructions, counts) in results {
        println!("{instructions} instructions -> {counts} SysTick counts");
        // Exact up to the clock calls' own few instructions and the truncation to whole counts.
        assert_eq!(
            counts,
            instructions / qemu_link::INSTRUCTIONS_PER_COST_COUNT,
            "{instructions} instructions"
        );
    }
}

/// `src/bin/authcost.rs` times the frame-MAC and CRC work of one tick of SPEC.md §8's example;
/// printed for docs/PERFORMANCE.md, "Authentication" (`-- --nocapture`).
#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn the_authentication_of_a_tick_costs_what_authcost_measures() {
    let Some(elf) = firmware() else { return };
    let mut link = QemuLink::boot(&program_path(&elf, "authcost")).expect("boot QEMU");
    let status = link
        .wait_exit(std::time::Duration::from_secs(60))
        .expect("authcost exits");
    assert!(
        status.success(),
        "authcost: {status}; {:#?}",
        link.console()
    );
    let results: Vec<(String, u64)> = link
        .console()
        .iter()
        .filter_map(|l| l.strip_prefix("authcost: "))
        .filter_map(|l| {
            let (what, rest) = l.split_once(' ')?;
            let counts = rest.strip_suffix(" counts per 100")?.parse().ok()?;
            Some((what.to_string(), counts))
        })
        .collect();
    assert_eq!(results.len(), 6, "{:#?}", link.console());
    for (what, counts) in &results {
        // Per repetition, in instructions (40 per count).
        let per = counts * qemu_link::INSTRUCTIONS_PER_COST_COUNT / 100;
        println!("authcost {what}: {per} instructions");
        assert!(per > 0, "{what}");
    }
    let of = |w: &str| {
        results
            .iter()
            .find(|(x, _)| x == w)
            .map(|(_, c)| *c)
            .unwrap()
    };
    // A MAC is a few SHA-256 blocks: more than a CRC, well under the tick's solve.
    assert!(of("verify-tickinput") > of("tag-tickoutput"));
    assert!(of("crc-bitwise-tickinput") > of("crc-table-tickinput"));
}

/// Forged and replayed frames injected under QEMU between the real host's ticks (the
/// firmware's side of tests/forgery.rs, briefer): every real tick is answered, and nothing is
/// answered to a forgery but a HelloAck to a replayed Hello, which the host drops.
#[test]
#[cfg_attr(
    qemu_missing,
    ignore = "qemu-system-arm not found (apt-get install qemu-system-arm)"
)]
fn forged_and_replayed_frames_under_qemu_are_refused_and_every_tick_is_served() {
    use protocol::auth::{session_key, FrameKey, HOST_TO_PLANNER};
    use std::io::Write as _;
    let Some(elf) = firmware() else { return };
    const FORGED_PER_TICK: usize = 100;
    // 5 000 forged frames in the default suite; the 10⁵ under `VIGIL_SOAK=1` (about
    // 15 minutes of emulation).
    let forged_ticks: u32 = if std::env::var_os("VIGIL_SOAK").is_some() {
        1_000
    } else {
        50
    };
    let started = Instant::now();
    let (cfg, robots, circles) = mission();
    let wire = emit_config(&cfg).unwrap();
    let link = QemuLink::boot_keyed(&elf, Some(&key_record(&TEAM))).expect("boot QEMU");
    let mut t = Transport::new(FromStd::new(link), LinkAuth::new(Role::Host, &TEAM));
    let nonce_h = [9u8; 16];
    t.send(1, &Message::Hello(Hello::new(nonce_h))).unwrap();
    let Ok((_, Message::HelloAck(ack))) = t.recv() else {
        panic!("no HelloAck")
    };
    // The attacker's copies of the real host's frames are made again here, byte for byte:
    // the Hello under the team key, the ticks under the session key (this test knows both).
    let mut buf = [0u8; protocol::MAX_FRAME_LEN];
    let team = FrameKey::new(&TEAM);
    let n = protocol::encode_signed(
        &Message::Hello(Hello::new(nonce_h)),
        1,
        &team,
        HOST_TO_PLANNER,
        0,
        &mut buf,
    )
    .unwrap();
    let hello = buf[..n].to_vec();
    let k_s = FrameKey::new(&session_key(&TEAM, &nonce_h, &ack.nonce_p));
    let mut seq = 1;
    let mut counter = 0;
    for part in ConfigSplitter::new(&wire).unwrap() {
        seq += 1;
        counter += 1;
        t.send(seq, &part).unwrap();
    }
    let (_, m) = t.recv().expect("ConfigAck");
    assert!(matches!(m, Message::ConfigAck(_)), "{m:?}");

    let mut rng = 0x5EEDu64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    let (mut forged, mut hellos, mut replays) = (0usize, 0usize, 0usize);
    let mut previous: Option<Vec<u8>> = None;
    for k in 0..forged_ticks {
        let mut batch = Vec::new();
        for i in 0..FORGED_PER_TICK {
            match (i % 10, &previous) {
                // The session's Hello again: answered with a HelloAck, never promoted.
                (0, _) => {
                    hellos += 1;
                    batch.extend_from_slice(&hello);
                }
                // The previous real tick again: a counter already seen.
                (1 | 2, Some(p)) => {
                    replays += 1;
                    batch.extend_from_slice(p);
                }
                // A TickInput under a random key, with a far-future seq and time.
                _ => {
                    let key = FrameKey::new(&Key(core::array::from_fn(|_| next() as u8)));
                    let mut input = wire_input(k, cfg.dt, &robots, &circles);
                    input.time_ms = u32::MAX;
                    let n = protocol::encode_signed(
                        &Message::TickInput(input),
                        u32::MAX,
                        &key,
                        HOST_TO_PLANNER,
                        next() as u32,
                        &mut buf,
                    )
                    .unwrap();
                    batch.extend_from_slice(&buf[..n]);
                }
            }
            forged += 1;
        }
        t.inner_mut().inner_mut().write_all(&batch).unwrap();
        let input = Message::TickInput(wire_input(k, cfg.dt, &robots, &circles));
        let s = seq_of(k);
        counter += 1;
        let n =
            protocol::encode_signed(&input, s, &k_s, HOST_TO_PLANNER, counter, &mut buf).unwrap();
        previous = Some(buf[..n].to_vec());
        t.send(s, &input).unwrap();
        loop {
            match t.recv() {
                Ok((h, Message::TickOutput(out))) if h.seq == s => {
                    assert_eq!(out.commands.len(), robots.len(), "tick {k}");
                    break;
                }
                Ok((h, m)) => panic!("tick {k}: unexpected answer to {}: {m:?}", h.seq),
                // The HelloAcks to the replayed Hello: the host has no Hello in flight.
                Err(protocol::RecvError::Decode(protocol::DecodeError::Replayed)) => {}
                Err(e) => panic!("tick {k}: {e}"),
            }
        }
    }
    let stats = t.stats();
    println!(
        "{forged} forged frames ({hellos} replayed Hellos, {replays} replayed ticks) around \
         {forged_ticks} ticks under QEMU in {:.1} s; host decoder {stats:?}",
        started.elapsed().as_secs_f64()
    );
    assert_eq!(
        stats.replayed as usize, hellos,
        "one HelloAck per replayed Hello"
    );
    assert_eq!(
        stats.errors(),
        stats.replayed,
        "nothing else but the HelloAcks"
    );
}
