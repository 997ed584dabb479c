//! Replays a QEMU run's wire Config and TickInputs on the host's f32 planner, built as the image
//! plans (the Config as the session sent it, which is what the image plans: its HelloAck's
//! features; the constraint screening on, as in the shipped image, or off with
//! `--no-screening`, as in an image built without the feature `screening`), for profiling the MCU's tick on the host
//! (`valgrind --tool=callgrind`): docs/PERFORMANCE.md, "Where an iteration's instructions go".
//!
//! ```text
//! cargo run --release -p system-tests --features trace --example tick_replay -- --record FILE [SCENARIO.toml]
//! valgrind --tool=callgrind target/release/examples/tick_replay --replay FILE [--repeat K] [--no-screening]
//! ```
//!
//! `--record` runs the scenario (the default, fig3, without a file) with the firmware image
//! under QEMU and writes the Config and every TickInput, as unsigned wire frames, to FILE;
//! `--replay` reads them back and runs the planner on them K times (1 by default), printing
//! the iterations' sum and median.

use std::time::Duration;

use hil_sim::link::serial::SerialLink;
use hil_sim::scenario::{Scenario, DEFAULT_SCENARIO};
use hil_sim::session::{run, RunOptions};
use planner::tick::Planner;
use planner::wire::{parse_config, parse_tick};
use protocol::auth::{FrameKey, Key};
use protocol::config::{ConfigAssembler, ConfigSplitter};
use protocol::frame::{encode_signed, parse_frame};
use protocol::message::Message;
use protocol::MAX_FRAME_LEN;

fn frame(msg: &Message, seq: u32) -> Vec<u8> {
    let key = FrameKey::new(&Key([0; protocol::auth::KEY_LEN]));
    let mut out = vec![0u8; MAX_FRAME_LEN];
    let n = encode_signed(msg, seq, &key, 0, 0, &mut out).expect("encode");
    out.truncate(n);
    out
}

fn record(path: &str, scenario: Option<&str>) {
    let s = match scenario {
        Some(p) => Scenario::from_toml(&std::fs::read_to_string(p).expect("read the scenario"))
            .expect("a valid scenario"),
        None => Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap(),
    };
    let opts = RunOptions {
        timeout: Duration::from_secs(5),
        // The Config as the image plans it (its HelloAck's features): recorded as sent.
        allow_missing_features: true,
        ..RunOptions::for_scenario(&s)
    };
    let elf = qemu_link::build_firmware().expect("the firmware image");
    let mut link = SerialLink::boot_qemu(&elf).expect("boot QEMU");
    let log = run(&s, &mut link, &opts, &mut |_| {}).expect("the QEMU run");
    let split = ConfigSplitter::new(&log.wire_config).expect("split the Config");
    let mut bytes = frame(&Message::ConfigBegin(split.begin()), 0);
    for i in 0..split.chunk_count() {
        bytes.extend(frame(&Message::ConfigChunk(split.chunk(i).unwrap()), 0));
    }
    for x in &log.exchanges {
        bytes.extend(frame(&Message::TickInput(x.input.clone()), x.seq));
    }
    std::fs::write(path, bytes).expect("write the record");
    println!("{} ticks recorded to {path}", log.exchanges.len());
}

fn replay(path: &str, repeat: usize, no_screening: bool) {
    let mut bytes = std::fs::read(path).expect("read the record");
    let mut assembler = ConfigAssembler::default();
    let mut config = None;
    let mut inputs = Vec::new();
    for f in bytes.split_mut(|b| *b == 0).filter(|f| !f.is_empty()) {
        let parsed = parse_frame(f).expect("a frame");
        match parsed.message {
            Message::TickInput(t) => inputs.push((parsed.header.seq, t)),
            m => {
                if let Some(c) = assembler.handle(&m).expect("a Config chunk") {
                    config = Some(c);
                }
            }
        }
    }
    // The Config as the image got it (the session sends what the image plans).
    let config = parse_config::<f32>(&config.expect("a Config")).unwrap();
    let mut iterations = Vec::new();
    for _ in 0..repeat {
        let mut host = Planner::<f32>::new(config.clone()).unwrap();
        host.without_screening = no_screening;
        for (seq, x) in &inputs {
            let out = host.tick(&parse_tick::<f32>(*seq, x)).unwrap();
            iterations.push(out.iterations);
            let _ = planner::solver::trace::take();
        }
    }
    let total: u64 = iterations.iter().map(|&i| u64::from(i)).sum();
    iterations.sort_unstable();
    println!(
        "{} ticks, {total} iterations, median {}, p90 {}, max {}",
        iterations.len(),
        iterations[iterations.len() / 2],
        iterations[iterations.len() * 9 / 10],
        iterations[iterations.len() - 1]
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1).cloned())
    };
    if let Some(p) = value("--record") {
        let scenario = args.iter().find(|a| a.ends_with(".toml")).cloned();
        record(&p, scenario.as_deref());
    } else if let Some(p) = value("--replay") {
        replay(
            &p,
            value("--repeat").and_then(|v| v.parse().ok()).unwrap_or(1),
            args.iter().any(|a| a == "--no-screening"),
        );
    } else {
        eprintln!(
            "usage: tick_replay --record FILE [SCENARIO.toml] | --replay FILE [--repeat K] [--no-screening]"
        );
        std::process::exit(2);
    }
}
