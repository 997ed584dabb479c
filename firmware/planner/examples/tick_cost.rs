//! Replays the benchmark's closed-loop runs and prints per-tick iteration statistics. Under
//! `valgrind --tool=callgrind --toggle-collect='*replay*'` it gives deterministic instruction
//! counts per tick (docs/PERFORMANCE.md):
//!
//! ```sh
//! cargo build --release -p planner --example tick_cost
//! valgrind --tool=callgrind --toggle-collect='*replay*' target/release/examples/tick_cost 1 f64
//! ```
use planner::tick::{Planner, TickInput};
use planner::Kernel;
use vigil_test_support::scenario::{cast_inputs, record, SIZES};

#[inline(never)]
fn replay<F: Kernel>(cfg: &planner::model::Config<F>, inputs: &[TickInput<F>]) -> Vec<u16> {
    let mut planner = Planner::new(cfg.clone()).expect("valid mission");
    inputs
        .iter()
        .map(|i| planner.tick(i).expect("tick").iterations)
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sizes: Vec<usize> = match args.get(1) {
        Some(s) => vec![s.parse().expect("size index 0..=3")],
        None => (0..SIZES.len()).collect(),
    };
    let f32_mode = args.get(2).is_some_and(|s| s == "f32");
    for k in sizes {
        let (cfg, inputs) = record(SIZES[k], 1, 200);
        let mut its = if f32_mode {
            replay(&cfg.cast::<f32>(), &cast_inputs::<f32>(&inputs))
        } else {
            replay(&cfg, &inputs)
        };
        its.sort_unstable();
        let total: u32 = its.iter().map(|&i| i as u32).sum();
        println!(
            "{} {}: {} ticks, iterations p50 {} p90 {} max {} total {}",
            SIZES[k],
            if f32_mode { "f32" } else { "f64" },
            its.len(),
            its[its.len() / 2],
            its[its.len() * 9 / 10],
            its[its.len() - 1],
            total
        );
    }
}
