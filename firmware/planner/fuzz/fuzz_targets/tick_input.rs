//! Fuzz target `tick_input`: arbitrary bytes as a sequence of TickInput frames into a `Server`
//! running a preset Config, and non-finite entries into a twin `Planner`. The property is
//! `vigil_test_support::planner_fuzz::check_tick_input`, shared with its proptest equivalent in
//! `firmware/planner/tests/fuzz_props.rs`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| vigil_test_support::planner_fuzz::check_tick_input(data));
