//! The session rules of protocol/SPEC.md that are not about a Config or a tick's numbers: a
//! Heartbeat is answered (a liveness probe), a Config with no targets is valid and holds the
//! robots still, and the time and sequence rules of a tick.

use planner::model::Config;
use planner::serve::{NoClock, Server};
use planner::wire::emit_config;
use protocol::units::cm_from_m;
use protocol::{
    ConfigSplitter, Header, Kind, Message, NackCode, RobotInput, Status, TickInput,
    PROTOCOL_VERSION,
};

fn header(kind: Kind, seq: u32) -> Header {
    Header {
        version: PROTOCOL_VERSION,
        kind,
        seq,
    }
}

fn send(server: &mut Server<f64>, seq: u32, msg: &Message) -> Option<Message> {
    server.handle(&header(msg.kind(), seq), msg, &mut NoClock)
}

fn configure(server: &mut Server<f64>, config: &Config<f64>) -> Message {
    let wire = emit_config(config).unwrap();
    let mut last = None;
    for (i, m) in ConfigSplitter::new(&wire).unwrap().enumerate() {
        last = send(server, 100 + u32::try_from(i).unwrap(), &m);
    }
    last.expect("the last chunk is answered")
}

fn tick(time_ms: u32, n: usize) -> Message {
    let mut t = TickInput {
        time_ms,
        ..TickInput::default()
    };
    for i in 0..n {
        t.robots
            .push(RobotInput {
                pos_cm: [cm_from_m(i as f32), 0],
                vel_mm_s: [0, 0],
                sensor_ok: true,
                link_ok: true,
            })
            .unwrap();
    }
    Message::TickInput(t)
}

#[test]
fn a_heartbeat_is_answered_whether_or_not_a_config_is_in_force() {
    let mut server = Server::<f64>::new();
    assert_eq!(
        send(&mut server, 7, &Message::Heartbeat),
        Some(Message::Heartbeat)
    );
    assert!(matches!(
        configure(&mut server, &Config::new(2, 0.1, 1.0)),
        Message::ConfigAck(_)
    ));
    assert_eq!(
        send(&mut server, 8, &Message::Heartbeat),
        Some(Message::Heartbeat)
    );
}

#[test]
fn a_config_without_targets_is_valid_and_holds_the_robots_still() {
    let mut server = Server::<f64>::new();
    let config = Config::<f64>::new(2, 0.1, 1.0);
    assert!(config.targets.is_empty());
    assert!(matches!(
        configure(&mut server, &config),
        Message::ConfigAck(_)
    ));
    match send(&mut server, 1, &tick(0, 2)) {
        Some(Message::TickOutput(out)) => {
            assert_eq!(out.telemetry.status, Status::Solved);
            assert!(out.telemetry.trace.is_empty());
            assert_eq!(out.commands.len(), 2);
            // Only the control effort is left in eq. 14a: its minimum is to stand still.
            for c in &out.commands {
                assert_eq!(c.vel_mm_s, [0, 0]);
            }
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn time_must_increase_and_the_sequence_must_be_newer() {
    let mut server = Server::<f64>::new();
    assert!(matches!(
        configure(&mut server, &Config::new(1, 0.1, 1.0)),
        Message::ConfigAck(_)
    ));
    assert!(matches!(
        send(&mut server, 1, &tick(100, 1)),
        Some(Message::TickOutput(_))
    ));
    // The same time again: refused as invalid input (the EKF predicts over time differences).
    match send(&mut server, 2, &tick(100, 1)) {
        Some(Message::Nack(n)) => assert_eq!(n.code, NackCode::InvalidInput, "{n:?}"),
        other => panic!("{other:?}"),
    }
    // An older sequence number: stale, whatever its time.
    match send(&mut server, 1, &tick(300, 1)) {
        Some(Message::Nack(n)) => assert_eq!(n.code, NackCode::StaleSequence, "{n:?}"),
        other => panic!("{other:?}"),
    }
    // A refused tick leaves no trace: the next newer one with a later time is served.
    assert!(matches!(
        send(&mut server, 3, &tick(200, 1)),
        Some(Message::TickOutput(_))
    ));
}
