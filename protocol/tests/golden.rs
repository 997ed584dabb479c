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
    "09 40 ac 02 04 59 a5 f2 cf 00",
    "11 41 ad 02 04 10 08 04 04 b5 07 80 04 57 1d d1 18 00",
    "10 42 ae 02 85 02 01 85 a3 f9 f0 04 d4 b7 7d 7c 00",
    "04 43 af 02 08 85 02 cd cc cc 3d 01 01 04 c0 3f 01 01 01 03 40 01 01 01 07 3f cd cc 4c 3d 01 01 03 a0 c1 01 03 a0 c1 01 03 a0 41 01 03 a0 41 01 07 80 3f cd cc cc 3d 05 17 b7 d1 38 01 07 70 41 cd cc 4c 3e 01 07 70 41 cd cc 4c 3e 07 cd cc 4c 3d 04 02 01 03 a0 40 01 03 a0 40 01 01 02 3f 01 01 01 01 01 03 80 3f 01 01 01 01 01 01 01 01 01 01 01 01 01 03 80 3f 01 01 01 01 01 01 01 01 01 03 80 3e 01 01 01 01 01 03 80 3e 01 01 02 c1 01 03 20 c1 01 01 01 01 01 01 02 bf 01 01 06 40 cd cc cc 3d 01 01 01 01 01 01 01 01 01 01 02 40 01 01 01 01 01 01 01 01 01 03 80 3e 01 01 01 01 01 04 80 3e 01 01 01 01 01 01 01 06 41 cd cc 4c 3e 01 01 01 05 cd cc 4c 3e 01 08 40 40 cd cc cc 3d 01 01 03 a0 c0 01 01 01 01 01 01 06 3f cd cc cc 3d 01 01 02 3f 01 01 06 40 66 66 66 3f 01 03 70 41 01 0e 80 3f c8 01 01 17 b7 d1 38 30 b1 3a cf 00",
    "13 44 b0 02 c4 e8 05 03 80 05 83 07 f8 0a f7 0a 0f bd 07 0a 40 a0 0a 23 c1 ec 13 d4 0c 01 0c 01 f3 17 b8 03 cf 0f 46 0a c8 01 06 80 4d 43 9f 4b 00",
    "0d 45 b1 02 03 b8 17 b7 17 b4 0b df 12 18 0a 01 32 a4 70 45 41 02 29 5c 4f 3f 5c 8f a2 3f 80 c5 66 9e 5f 7d cf 00",
    "04 46 b2 02 31 2b 73 65 6e 73 69 6e 67 5f 7a 6f 6e 65 73 5b 31 5d 2e 63 6f 76 3a 20 6e 6f 74 20 70 6f 73 69 74 69 76 65 20 64 65 66 69 6e 69 74 65 45 bc f2 56 00",
    "08 47 b3 02 de 77 a0 bd 00",
    "0d 48 b4 02 de ca 82 da 01 1f 95 86 7a 00",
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
    // SPEC.md, "Worked example": tag 0x47, seq 307 = b3 02, CRC-32C(47 b3 02) = 0xbda077de.
    let w = wire(&Message::Heartbeat);
    assert_eq!(w, [0x08, 0x47, 0xb3, 0x02, 0xde, 0x77, 0xa0, 0xbd, 0x00]);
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
        (Status::BudgetExhausted, 5),
    ];
    for (status, code) in codes {
        let mut buf = [0u8; 4];
        let bytes = postcard::to_slice(&status, &mut buf).unwrap();
        assert_eq!(bytes, [code], "{status:?}");
    }
}
