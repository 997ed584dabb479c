//! Fuzz target: arbitrary bytes, cut in arbitrary chunks, into the incremental decoder and the
//! Config assembler. Properties: no panic; every decoded frame re-encodes, and the re-encoding
//! decodes to the same header and re-encodes to the same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::{encode_frame, ConfigAssembler, Decoder, FeedResult, MAX_FRAME_LEN};

fuzz_target!(|data: &[u8]| {
    // The first byte picks the chunk length, as a UART or a pty read would cut the stream.
    let Some((&cut, stream)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(cut % 64) + 1;
    let mut decoder = Decoder::new();
    let mut assembler = ConfigAssembler::new();
    for piece in stream.chunks(chunk) {
        let mut pending = piece;
        loop {
            match decoder.feed(pending) {
                FeedResult::Consumed => break,
                FeedResult::Error { remaining, .. } => pending = remaining,
                FeedResult::Frame {
                    header,
                    message,
                    remaining,
                } => {
                    let _ = assembler.handle(&message);
                    let mut buf = [0u8; MAX_FRAME_LEN];
                    let n = encode_frame(&message, header.seq, &mut buf)
                        .expect("a decoded message re-encodes");
                    let mut check = Decoder::new();
                    match check.feed(&buf[..n]) {
                        FeedResult::Frame {
                            message: m2,
                            header: h2,
                            ..
                        } => {
                            assert_eq!(h2, header);
                            let mut again = [0u8; MAX_FRAME_LEN];
                            let n2 = encode_frame(&m2, h2.seq, &mut again).expect("re-encodes");
                            assert_eq!(&again[..n2], &buf[..n]);
                        }
                        other => panic!("re-encoded frame does not decode: {other:?}"),
                    }
                    pending = remaining;
                }
            }
        }
    }
});
