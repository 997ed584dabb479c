//! Fuzz target `payload`: arbitrary raw frames given a correct CRC-32C and COBS, to reach the
//! payload parsers. The property is `vigil_test_support::protocol_fuzz::check_payload`, shared
//! with its proptest equivalent in `protocol/tests/fuzz_props.rs`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vigil_test_support::protocol_fuzz::check_payload(data));
