//! Fuzz target `decoder`: arbitrary bytes, cut in arbitrary chunks, into the incremental decoder
//! and the Config assembler. The property is `protocol_fuzz::check_decoder` (src/lib.rs), shared
//! with its proptest equivalent in `protocol/tests/fuzz_props.rs`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| protocol_fuzz::check_decoder(data));
