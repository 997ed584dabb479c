//! The Config transfer's failure modes: each gives its typed error, and nothing but a complete,
//! consistent transfer yields a Config.
#![allow(
    clippy::cast_possible_truncation,
    reason = "a serialised Config is at most CONFIG_MAX_LEN ≤ u16::MAX bytes"
)]

mod common;

use common::full_config;
use protocol::*;

fn parts() -> (ConfigBegin, Vec<ConfigChunk>) {
    let split = ConfigSplitter::new(&full_config()).unwrap();
    let begin = split.begin();
    let chunks = (0..split.chunk_count())
        .map(|i| split.chunk(i).unwrap())
        .collect();
    (begin, chunks)
}

#[test]
fn chunk_without_begin_is_no_transfer() {
    let (_, chunks) = parts();
    let mut asm = ConfigAssembler::new();
    assert_eq!(asm.chunk(&chunks[0]), Err(ChunkError::NoTransfer));
}

#[test]
fn duplicate_chunk_is_reported_and_ignored() {
    let (begin, chunks) = parts();
    let mut asm = ConfigAssembler::new();
    asm.begin(&begin).unwrap();
    assert_eq!(asm.chunk(&chunks[0]), Ok(None));
    assert_eq!(
        asm.chunk(&chunks[0]),
        Err(ChunkError::Duplicate { index: 0 })
    );
    let mut last = None;
    for c in &chunks[1..] {
        last = asm.chunk(c).unwrap();
    }
    assert_eq!(last, Some(full_config()));
}

#[test]
fn missing_chunk_is_out_of_order_and_aborts() {
    let (begin, chunks) = parts();
    assert!(chunks.len() >= 2);
    let mut asm = ConfigAssembler::new();
    asm.begin(&begin).unwrap();
    assert_eq!(
        asm.chunk(&chunks[1]),
        Err(ChunkError::OutOfOrder {
            expected: 0,
            got: 1
        })
    );
    assert_eq!(asm.in_progress(), None);
    assert_eq!(asm.chunk(&chunks[0]), Err(ChunkError::NoTransfer));
}

#[test]
fn wrong_length_chunk_aborts() {
    let (begin, chunks) = parts();
    let mut asm = ConfigAssembler::new();
    asm.begin(&begin).unwrap();
    let mut short = chunks[0].clone();
    short.data.pop();
    assert_eq!(asm.chunk(&short), Err(ChunkError::BadLength { index: 0 }));
    assert_eq!(asm.in_progress(), None);
}

#[test]
fn altered_chunk_fails_the_whole_config_crc() {
    let (begin, mut chunks) = parts();
    chunks[0].data[10] ^= 0x40;
    let mut asm = ConfigAssembler::new();
    asm.begin(&begin).unwrap();
    let mut result = Ok(None);
    for c in &chunks {
        result = asm.chunk(c);
    }
    assert_eq!(result, Err(ChunkError::CrcMismatch));
}

#[test]
fn crc_valid_bytes_that_are_no_config_are_malformed() {
    // One chunk of 0xFF bytes: a valid transfer of bytes postcard cannot read as a Config.
    let bytes = [0xFFu8; 40];
    let begin = ConfigBegin {
        total_len: bytes.len() as u16,
        chunk_count: 1,
        crc32: frame::FRAME_CRC.checksum(&bytes),
    };
    let chunk = ConfigChunk {
        index: 0,
        data: heapless::Vec::from_slice(&bytes).unwrap(),
    };
    let mut asm = ConfigAssembler::new();
    asm.begin(&begin).unwrap();
    assert_eq!(asm.chunk(&chunk), Err(ChunkError::Malformed));
}

#[test]
fn inconsistent_begin_is_refused() {
    let (begin, _) = parts();
    let mut asm = ConfigAssembler::new();
    let zero = ConfigBegin {
        total_len: 0,
        ..begin
    };
    assert_eq!(
        asm.begin(&zero),
        Err(ChunkError::BadTotalLength { total_len: 0 })
    );
    let huge = ConfigBegin {
        total_len: (CONFIG_MAX_LEN + 1) as u16,
        ..begin
    };
    assert!(matches!(
        asm.begin(&huge),
        Err(ChunkError::BadTotalLength { .. })
    ));
    let count = ConfigBegin {
        chunk_count: begin.chunk_count + 1,
        ..begin
    };
    assert_eq!(
        asm.begin(&count),
        Err(ChunkError::BadChunkCount {
            chunk_count: begin.chunk_count + 1
        })
    );
    assert_eq!(asm.in_progress(), None);
}

#[test]
fn a_new_begin_restarts_the_transfer() {
    let (begin, chunks) = parts();
    let mut asm = ConfigAssembler::new();
    asm.begin(&begin).unwrap();
    asm.chunk(&chunks[0]).unwrap();
    asm.begin(&begin).unwrap();
    assert_eq!(asm.in_progress(), Some((0, begin.chunk_count)));
    let mut last = None;
    for c in &chunks {
        last = asm.chunk(c).unwrap();
    }
    assert_eq!(last, Some(full_config()));
}
