//! Golden bytes: one instance of every message, pinned on the wire (frames with sequence
//! number 300 + kind code, signed as `signing` says with the keys of tests/common: team key
//! 32 × 0x5A, nonces 16 × 0x11 and 16 × 0x22). A change here is a change of the wire format: bump
//! PROTOCOL_VERSION and update SPEC.md.

mod common;

use protocol::*;

fn hex(bytes: &[u8]) -> String {
    bytes
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Whether the planner sends this kind (HelloAck, TickOutput, Nack, ConfigAck).
fn from_planner(kind: Kind) -> bool {
    matches!(
        kind,
        Kind::HelloAck | Kind::TickOutput | Kind::Nack | Kind::ConfigAck
    )
}

/// The signing of a golden frame: a Hello under the team key with counter 0, a HelloAck under
/// the session key with counter 0, any other frame under the session key with counter = its
/// kind code; the direction is its sender's.
fn signing(kind: Kind) -> (auth::FrameKey, u8, u32) {
    let link = if from_planner(kind) {
        auth::PLANNER_TO_HOST
    } else {
        auth::HOST_TO_PLANNER
    };
    match kind {
        Kind::Hello => (auth::FrameKey::new(&common::TEAM), link, 0),
        Kind::HelloAck => (common::session_key(), link, 0),
        k => (common::session_key(), link, u32::from(k.code())),
    }
}

fn wire(msg: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let (key, link, counter) = signing(msg.kind());
    let seq = 300 + u32::from(msg.kind().code());
    let n = encode_signed(msg, seq, &key, link, counter, &mut buf).unwrap();
    buf[..n].to_vec()
}

const GOLDEN: [&str; 9] = [
    "15 60 ac 02 06 11 11 11 11 11 11 11 11 11 11 11 11 11 11 11 11 01 0d f1 63 6c c1 f6 5f ca 9c 6d 66 8e f3 00",
    "21 61 ad 02 06 10 08 04 04 c3 07 80 04 01 01 01 22 22 22 22 22 22 22 22 22 22 22 22 22 22 22 22 01 09 7f b1 60 3e 74 be ec 6d 04 68 72 f4 00",
    "0c 62 ae 02 92 02 01 82 fe fb ab 0d 0e 02 29 f1 d2 fc dc 66 5a 9e 4e 67 c5 1d 00",
    "04 63 af 02 08 92 02 cd cc cc 3d 01 01 04 c0 3f 01 01 01 03 40 01 01 01 09 3f cd cc 4c 3d 01 01 01 01 03 a0 c1 01 03 a0 c1 01 03 a0 41 01 03 a0 41 01 0b 80 3f cd cc cc 3d 0a d7 a3 3c 01 03 20 41 05 17 b7 d1 38 01 07 70 41 cd cc 4c 3e 01 07 70 41 cd cc 4c 3e 07 cd cc 4c 3d 04 02 01 03 a0 40 01 03 a0 40 01 01 02 3f 01 01 01 01 01 03 80 3f 01 01 01 01 01 01 01 01 01 01 01 01 01 03 80 3f 01 01 01 01 01 01 01 01 01 03 80 3e 01 01 01 01 01 03 80 3e 01 01 02 c1 01 03 20 c1 01 01 01 01 01 01 02 bf 01 01 06 40 cd cc cc 3d 01 01 01 01 01 01 01 01 01 01 02 40 01 01 01 01 01 01 01 01 01 03 80 3e 01 01 01 01 01 04 80 3e 01 01 01 01 01 01 01 06 41 cd cc 4c 3e 01 01 01 05 cd cc 4c 3e 01 08 40 40 cd cc cc 3d 01 01 03 a0 c0 01 01 01 01 01 01 06 3f cd cc cc 3d 01 01 02 3f 01 01 06 40 66 66 66 3f 01 03 70 41 01 0d 80 3f c8 01 01 17 b7 d1 38 01 01 01 0e 03 92 80 28 a1 bd cd 1b 5b 3f 6c fd e9 00",
    "13 64 b0 02 c4 e8 05 03 80 05 83 07 f8 0a f7 0a 0f bd 07 0a 40 a0 0a 23 c1 ec 13 d4 0c 01 0c 01 f3 17 b8 03 cf 0f 46 0a c8 01 02 80 0e 04 cd 1d 5f 47 9a e1 b7 ae 98 ab 70 2e 00",
    "0d 65 b1 02 03 b8 17 b7 17 b4 0b df 12 22 0a 01 32 a4 70 45 41 02 29 5c 4f 3f 5c 8f a2 3f 80 c5 66 01 05 d9 d1 63 8f 1c db ff 51 12 c1 83 46 00",
    "04 66 b2 02 3b 2b 73 65 6e 73 69 6e 67 5f 7a 6f 6e 65 73 5b 31 5d 2e 63 6f 76 3a 20 6e 6f 74 20 70 6f 73 69 74 69 76 65 20 64 65 66 69 6e 69 74 65 01 06 bd 85 23 43 d1 1f b7 67 e8 19 3b 3f 00",
    "04 67 b3 02 0e 07 f2 ad 4f 43 93 35 18 c2 3f d2 fb 63 00",
    "17 68 b4 02 de ca 82 da 01 01 08 57 83 29 bf 60 1c 60 41 c1 84 d7 de 00",
];

#[test]
fn every_message_has_its_pinned_wire_bytes() {
    for (msg, golden) in common::sample_messages().iter().zip(GOLDEN) {
        assert_eq!(hex(&wire(msg)), golden, "{:?}", msg.kind());
    }
}

#[test]
fn pinned_bytes_decode_to_the_sample_messages_and_verify() {
    for (msg, golden) in common::sample_messages().iter().zip(GOLDEN) {
        let mut bytes: Vec<u8> = golden
            .split(' ')
            .map(|h| u8::from_str_radix(h, 16).unwrap())
            .collect();
        let n = bytes.len() - 1;
        let f = parse_frame(&mut bytes[..n]).unwrap();
        assert_eq!(f.header.seq, 300 + u32::from(msg.kind().code()));
        assert_eq!(&f.message, msg);
        let (key, link, counter) = signing(msg.kind());
        assert_eq!((f.trailer.link_id, f.trailer.counter), (link, counter));
        assert!(key.verify(f.signed, &f.trailer.tag), "{:?}", msg.kind());
        let other = auth::FrameKey::new(&Key([0x5B; 32]));
        assert!(!other.verify(f.signed, &f.trailer.tag));
    }
}

#[test]
fn heartbeat_frame_matches_the_worked_example_in_spec() {
    // SPEC.md, "Worked example": the host's Heartbeat with seq 307 and counter 7 under the
    // tests' session key.
    let w = wire(&Message::Heartbeat);
    assert_eq!(hex(&w), WORKED_EXAMPLE);
}

const WORKED_EXAMPLE: &str = "04 67 b3 02 0e 07 f2 ad 4f 43 93 35 18 c2 3f d2 fb 63 00";

#[test]
fn every_status_has_its_pinned_code() {
    // SPEC.md 5.5: a status is its code, one byte.
    let codes = [
        (Status::Solved, 0u8),
        (Status::IterationLimit, 1),
        (Status::Infeasible, 2),
        (Status::Stalled, 3),
        (Status::NumericalFault, 4),
        (Status::BudgetExhausted, 5),
    ];
    for (status, code) in codes {
        let mut buf = [0u8; 4];
        let bytes = postcard::to_slice(&status, &mut buf).unwrap();
        assert_eq!(bytes, [code], "{status:?}");
    }
}
