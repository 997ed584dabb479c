//! Fuzz target `decoder`: arbitrary bytes, cut in arbitrary chunks, into the incremental decoder
//! and the Config assembler. The property is `vigil_test_support::protocol_fuzz::check_decoder`,
//! shared with its proptest equivalent in `protocol/tests/fuzz_props.rs`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vigil_test_support::protocol_fuzz::check_decoder(data));
