//! Soak: the planner behind its wire protocol (every frame encoded, decoded, answered by
//! `serve::Server`) in a closed loop of many ticks: no panic, every command finite and within
//! its bound, and no memory growth (the process's resident set, sampled from /proc).
//!
//! The default run is 3 000 ticks; `VIGIL_SOAK=1` runs the full 10⁵
//! (`VIGIL_SOAK=1 cargo test -p planner --release --test soak`).

use nalgebra::Vector2;
use planner::serve::{NoClock, Server};
use planner::wire::emit_config;
use protocol::auth::FrameKey;
use protocol::units::mps_from_mm_s;
use protocol::{
    encode_signed, parse_frame, ConfigSplitter, Header, Hello, Key, Message, MAX_FRAME_LEN,
};
use vigil_test_support::scenario::{mission, wire_input, SIZES};

fn ticks() -> u32 {
    if std::env::var_os("VIGIL_SOAK").is_some() {
        100_000
    } else {
        3_000
    }
}

/// Resident set size in bytes (Linux /proc/self/statm, second field, in pages).
fn rss_bytes() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").expect("/proc/self/statm");
    let pages: u64 = statm.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4096
}

/// Encodes, parses and hands one message to the server, as the wire would (signed under the
/// insecure key and not authenticated: this test is about the server; protocol/tests/auth.rs
/// and tests/forgery.rs are about the authentication).
fn exchange(server: &mut Server<f64>, seq: u32, msg: &Message) -> Option<Message> {
    let key = FrameKey::new(&Key::INSECURE);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_signed(msg, seq, &key, 0, seq, &mut buf).expect("encode");
    // The frame without its trailing delimiter, as the decoder sees it.
    let f = parse_frame(&mut buf[..n - 1]).expect("decode");
    let (header, decoded): (Header, Message) = (f.header, f.message);
    let reply = server.handle(&header, &decoded, &mut NoClock)?;
    let n = encode_signed(&reply, header.seq, &key, 1, seq, &mut buf).expect("encode reply");
    Some(
        parse_frame(&mut buf[..n - 1])
            .expect("decode reply")
            .message,
    )
}

#[test]
fn a_long_closed_loop_stays_finite_bounded_and_flat_in_memory() {
    let (cfg, mut robots, circles) = mission(SIZES[1], 7);
    let u_max = cfg.limits.speed.per_axis();
    let mut server = Server::<f64>::new();
    assert!(matches!(
        exchange(&mut server, 1, &Message::Hello(Hello::new([0; 16]))),
        Some(Message::HelloAck(_))
    ));
    let mut seq = 1;
    let mut ack = None;
    for m in ConfigSplitter::new(&emit_config(&cfg).unwrap()).unwrap() {
        seq += 1;
        ack = exchange(&mut server, seq, &m);
    }
    assert!(matches!(ack, Some(Message::ConfigAck(_))));

    let total = ticks();
    let mut rss_after_warmup = 0;
    for k in 0..total {
        let input = wire_input(k, cfg.dt, &robots, &circles);
        seq += 1;
        let Some(Message::TickOutput(out)) = exchange(&mut server, seq, &Message::TickInput(input))
        else {
            panic!("tick {k}: no TickOutput");
        };
        assert_eq!(out.commands.len(), robots.len());
        for (r, c) in robots.iter_mut().zip(out.commands.iter()) {
            let u = c.vel_mm_s.map(|v| f64::from(mps_from_mm_s(v)));
            assert!(
                u.iter().all(|v| v.is_finite() && v.abs() <= u_max + 1e-9),
                "tick {k}: {u:?}"
            );
            *r += Vector2::new(u[0], u[1]) * cfg.dt;
        }
        assert!(
            out.telemetry.trace.iter().all(|v| v.is_finite()),
            "tick {k}"
        );
        assert!(out.telemetry.objective.is_finite(), "tick {k}");
        if k == total / 10 {
            rss_after_warmup = rss_bytes();
        }
    }
    let growth = rss_bytes().saturating_sub(rss_after_warmup);
    println!("{total} ticks; resident set grew by {growth} bytes after the first tenth");
    // Nothing in the planner or the protocol allocates: any growth is the test harness's.
    assert!(growth < 256 * 1024, "resident set grew by {growth} bytes");
    assert_eq!(server.stats().ticks, total);
}
