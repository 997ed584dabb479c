//! Golden bytes: one instance of every message, pinned on the wire (frames with sequence
//! number 300 + kind code). A change here is a change of the wire format: bump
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

fn wire(msg: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(msg, 300 + u32::from(msg.kind().code()), &mut buf).unwrap();
    buf[..n].to_vec()
}

const GOLDEN: [&str; 9] = [
    "09 20 ac 02 02 dd 09 d0 95 00",
    "11 21 ad 02 02 10 08 08 08 d5 06 80 04 34 96 68 53 00",
    "10 22 ae 02 f6 01 01 de e1 a5 b8 01 2f a1 99 23 00",
    "04 23 af 02 07 f6 01 cd cc cc 3d 01 04 c0 3f 01 01 03 a0 c1 01 03 a0 c1 01 03 a0 41 01 03 a0 41 01 07 80 3f cd cc cc 3d 05 17 b7 d1 38 01 07 70 41 cd cc 4c 3e 01 07 70 41 cd cc 4c 3e 07 cd cc 4c 3d 04 02 01 03 a0 40 01 03 a0 40 01 01 02 3f 01 01 01 01 01 03 80 3f 01 01 01 01 01 01 01 01 01 01 01 01 01 03 80 3f 01 01 01 01 01 01 01 01 01 03 80 3e 01 01 01 01 01 03 80 3e 01 01 02 c1 01 03 20 c1 01 01 01 01 01 01 02 bf 01 01 06 40 cd cc cc 3d 01 01 01 01 01 01 01 01 01 01 02 40 01 01 01 01 01 01 01 01 01 03 80 3e 01 01 01 01 01 04 80 3e 01 01 01 01 01 01 01 06 41 cd cc 4c 3e 01 01 01 05 cd cc 4c 3e 01 08 40 40 cd cc cc 3d 01 01 03 a0 c0 01 01 01 01 01 01 06 3f cd cc cc 3d 01 01 02 3f 01 01 06 40 66 66 66 3f 01 03 70 41 01 0e 80 3f c8 01 01 17 b7 d1 38 8a 30 ad 5f 00",
    "0f 24 b0 02 c4 e8 05 03 80 05 83 07 0f bd 07 12 40 a0 0a 23 c1 ec 13 d4 0c 01 f3 17 b8 03 0a c8 01 06 80 87 4c 47 fd 00",
    "0d 25 b1 02 03 b8 17 b7 17 b4 0b df 12 18 0a 01 32 a4 70 45 41 02 29 5c 4f 3f 5c 8f a2 3f 80 c5 66 b6 c3 70 3d 00",
    "04 26 b2 02 31 2b 73 65 6e 73 69 6e 67 5f 7a 6f 6e 65 73 5b 31 5d 2e 63 6f 76 3a 20 6e 6f 74 20 70 6f 73 69 74 69 76 65 20 64 65 66 69 6e 69 74 65 01 86 27 ce 00",
    "08 27 b3 02 13 0c 81 9b 00",
    "0d 28 b4 02 de ca 82 da 01 b4 3b 86 6d 00",
];

#[test]
fn every_message_has_its_pinned_wire_bytes() {
    for (msg, golden) in common::sample_messages().iter().zip(GOLDEN) {
        assert_eq!(hex(&wire(msg)), golden, "{:?}", msg.kind());
    }
}

#[test]
fn pinned_bytes_decode_to_the_sample_messages() {
    for (msg, golden) in common::sample_messages().iter().zip(GOLDEN) {
        let bytes: Vec<u8> = golden
            .split(' ')
            .map(|h| u8::from_str_radix(h, 16).unwrap())
            .collect();
        let mut d = Decoder::new();
        let FeedResult::Frame {
            header,
            message,
            remaining,
        } = d.feed(&bytes)
        else {
            panic!("{golden} does not decode");
        };
        assert!(remaining.is_empty());
        assert_eq!(header.seq, 300 + u32::from(msg.kind().code()));
        assert_eq!(&message, msg);
    }
}

#[test]
fn heartbeat_frame_matches_the_worked_example_in_spec() {
    // SPEC.md, "Worked example": tag 0x27, seq 307 = b3 02, CRC-32C(27 b3 02) = 0x9b810c13.
    let w = wire(&Message::Heartbeat);
    assert_eq!(w, [0x08, 0x27, 0xb3, 0x02, 0x13, 0x0c, 0x81, 0x9b, 0x00]);
}

#[test]
fn every_status_has_its_pinned_code() {
    // SPEC.md 5.5: a status is its code, one byte.
    let codes = [
        (Status::Solved, 0u8),
        (Status::IterationLimit, 1),
        (Status::Infeasible, 2),
        (Status::Stalled, 3),
        (Status::NumericalFault, 4),
    ];
    for (status, code) in codes {
        let mut buf = [0u8; 4];
        let bytes = postcard::to_slice(&status, &mut buf).unwrap();
        assert_eq!(bytes, [code], "{status:?}");
    }
}
