//! The planner's wire session: Hello, Config transfer, ticks, refusals — over a real OS byte
//! stream with the firmware's tick loop (`serve::run`) on the other end.
#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: robot indices below MAX_ROBOTS"
)]

use std::os::unix::net::UnixStream;
use std::thread;

use embedded_io_adapters::std::FromStd;
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use planner::model::{CommZone, Config, SensingZone, TargetPrior};
use planner::serve::{run, NoClock, Server};
use planner::wire::emit_config;
use protocol::units::mps_from_mm_s;
use protocol::{
    ConfigSplitter, Hello, Key, LinkAuth, Message, NackCode, RecvError, Role, TickInput, Transport,
};
use vigil_test_support::session::three_robots_measuring;

/// The team key of the session.
const TEAM: Key = Key([0x42; 32]);

fn mission() -> Config<f64> {
    let mut c = Config::<f64>::new(3, 0.1, 1.0);
    c.w_control = 1e-3;
    c.targets
        .push(TargetPrior {
            mean: Vector4::new(2.0, 0.0, 0.1, 0.0),
            cov: Matrix4::identity(),
        })
        .unwrap();
    c.sensing_zones
        .push(SensingZone {
            mean: Vector2::new(0.0, 2.0),
            cov: Matrix2::identity() * 0.1,
            radius: 0.5,
            eps: 0.1,
        })
        .unwrap();
    c.comm_zones
        .push(CommZone {
            mean: Vector2::new(0.0, -3.0),
            cov: Matrix2::identity() * 0.1,
            delta: 0.5,
            eps: 0.9,
        })
        .unwrap();
    c
}

fn tick(k: u32) -> TickInput {
    three_robots_measuring(k, [2.0, 0.0])
}

fn send_config(
    host: &mut Transport<FromStd<UnixStream>>,
    cfg: &protocol::Config,
    seq: &mut u32,
) -> Message {
    for m in ConfigSplitter::new(cfg).unwrap() {
        *seq += 1;
        host.send(*seq, &m).unwrap();
    }
    host.recv().unwrap().1
}

#[test]
fn a_whole_session_over_a_socket_pair() {
    let (a, b) = UnixStream::pair().unwrap();
    let planner = thread::spawn(move || {
        let mut t = Transport::new(FromStd::new(b), LinkAuth::new(Role::Planner, &TEAM));
        let mut server = Server::<f64>::new();
        let end = run(&mut t, &mut server, &mut NoClock);
        (end.map(|_| ()), server.stats(), t.stats())
    });
    let mut host = Transport::new(FromStd::new(a), LinkAuth::new(Role::Host, &TEAM));
    let mut seq = 0;

    host.send(1, &Message::Hello(Hello::new([7; 16]))).unwrap();
    assert!(matches!(host.recv().unwrap().1, Message::HelloAck(_)));

    // A tick before any Config is refused.
    host.send(2, &Message::TickInput(tick(0))).unwrap();
    let (h, m) = host.recv().unwrap();
    assert_eq!(h.seq, 2);
    assert!(matches!(m, Message::Nack(n) if n.code == NackCode::NotConfigured));
    seq = seq.max(2);

    // A valid Config is acknowledged.
    let good = emit_config(&mission()).unwrap();
    assert!(matches!(
        send_config(&mut host, &good, &mut seq),
        Message::ConfigAck(_)
    ));

    // An invalid one is refused with the field named, and the previous one stays.
    let mut bad = good.clone();
    bad.sensing_zones[0].cov = [0.1, 0.5, 0.1];
    match send_config(&mut host, &bad, &mut seq) {
        Message::Nack(n) => {
            assert_eq!(n.code, NackCode::InvalidConfig);
            assert_eq!(
                n.detail.as_str(),
                "sensing_zones[0].cov: not positive definite"
            );
        }
        other => panic!("expected a Nack, got {other:?}"),
    }

    // Ticks are served; commands are within the bound; seq is echoed.
    for k in 1..=20u32 {
        let s = 100 + k;
        host.send(s, &Message::TickInput(tick(k))).unwrap();
        let (h, m) = host.recv().unwrap();
        assert_eq!(h.seq, s);
        let Message::TickOutput(out) = m else {
            panic!("tick {k}: {m:?}")
        };
        assert_eq!(out.commands.len(), 3);
        for c in &out.commands {
            for v in c.vel_mm_s {
                assert!(mps_from_mm_s(v).abs() <= 1.0);
            }
        }
        assert_eq!(out.telemetry.trace.len(), 1);
    }
    // A stale sequence number is refused, never served.
    host.send(105, &Message::TickInput(tick(30))).unwrap();
    assert!(
        matches!(host.recv().unwrap().1, Message::Nack(n) if n.code == NackCode::StaleSequence)
    );

    // Line noise is skipped: the next good frame is answered.
    std::io::Write::write_all(
        host.inner_mut().inner_mut(),
        &[0x05, 0x33, 0x99, 0x12, 0x00],
    )
    .unwrap();
    host.send(200, &Message::TickInput(tick(40))).unwrap();
    assert!(matches!(host.recv().unwrap().1, Message::TickOutput(_)));

    drop(host);
    let (end, stats, link) = planner.join().unwrap();
    assert!(matches!(
        end,
        Err(planner::serve::ServeError::Recv(RecvError::Eof))
    ));
    assert_eq!(stats.ticks, 21);
    assert_eq!(stats.configs, 1);
    assert_eq!(stats.nacks, 3);
    assert_eq!(link.errors(), 1, "the noise frame is counted");
}
