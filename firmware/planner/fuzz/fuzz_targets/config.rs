//! Fuzz target `config`: arbitrary bytes as a Config transfer's payload into a `Server` that
//! runs a known-good Config (f32 and f64 planners). The property is
//! `vigil_test_support::planner_fuzz::check_config`, shared with its proptest equivalent in
//! `firmware/planner/tests/fuzz_props.rs`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vigil_test_support::planner_fuzz::check_config(data));
