//! The Transport over a real OS byte stream (a Unix socket pair standing in for a pty), via
//! embedded-io-adapters, as the host uses it.
#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: small sequence numbers"
)]

mod common;

use std::os::unix::net::UnixStream;

use embedded_io_adapters::std::FromStd;
use protocol::*;

#[test]
fn messages_cross_a_socket_pair_and_noise_is_reported_then_skipped() {
    let (a, b) = UnixStream::pair().unwrap();
    let mut host = Transport::new(FromStd::new(a), common::host_in_session());
    let mut planner = Transport::new(FromStd::new(b), common::planner_in_session());

    // Line noise first: written raw, ended by a delimiter.
    std::io::Write::write_all(host.inner_mut().inner_mut(), &[0x12, 0x34, 0x56, 0x00]).unwrap();
    assert!(matches!(
        planner.recv(),
        Err(RecvError::Decode(DecodeError::Malformed))
    ));
    // Each message from the end that sends it to the end that receives it; not the HelloAck,
    // which would set up a new session (tests/auth.rs has the handshake).
    let msgs: Vec<Message> = common::sample_messages()
        .into_iter()
        .filter(|m| !matches!(m, Message::HelloAck(_)))
        .collect();
    for (seq, msg) in msgs.iter().enumerate() {
        let (from, to) = if msg.kind().received_by(Role::Planner) {
            (&mut host, &mut planner)
        } else {
            (&mut planner, &mut host)
        };
        from.send(seq as u32, msg).unwrap();
        let (header, back) = to.recv().unwrap();
        assert_eq!(header.seq, seq as u32);
        assert_eq!(&back, msg);
    }
    drop(host);
    assert!(matches!(planner.recv(), Err(RecvError::Eof)));
    let stats = planner.stats();
    assert_eq!(stats.malformed, 1);
    assert_eq!(stats.errors(), 1);
}

#[test]
fn send_refuses_an_inconsistent_tick_input() {
    let (a, _b) = UnixStream::pair().unwrap();
    let mut t = Transport::new(FromStd::new(a), common::host_in_session());
    let mut input = common::sample_tick_input();
    input.measurements[0].robot = 9;
    let err = t.send(1, &Message::TickInput(input)).unwrap_err();
    assert!(matches!(
        err,
        SendError::Encode(EncodeError::InvalidTickInput(
            TickInputError::RobotOutOfRange { .. }
        ))
    ));
}
