//! Replays the benchmark's closed-loop runs and prints per-tick iteration statistics. Under
//! `valgrind --tool=callgrind --toggle-collect='*replay*'` it gives deterministic instruction
//! counts per tick (docs/PERFORMANCE.md):
//!
//! ```sh
//! cargo build --release -p planner --example tick_cost
//! valgrind --tool=callgrind --toggle-collect='*replay*' target/release/examples/tick_cost 1 f64
//! target/release/examples/tick_cost [SIZE] [f32] [flyable]
//! ```
use planner::model::RobotLimits;
use planner::solver::Status;
use planner::tick::{Planner, TickInput, TickStatus};
use planner::Kernel;
use vigil_test_support::scenario::{cast_inputs, record_with, SIZES};

/// Each tick's iterations, and the ticks (index, status) that did not end `Solved`.
#[inline(never)]
fn replay<F: Kernel>(
    cfg: &planner::model::Config<F>,
    inputs: &[TickInput<F>],
) -> (Vec<u16>, Vec<(usize, String)>) {
    let mut planner = Planner::new(cfg.clone()).expect("valid mission");
    let mut unsolved = Vec::new();
    let its = inputs
        .iter()
        .enumerate()
        .map(|(k, i)| {
            let out = planner.tick(i).expect("tick");
            match out.status {
                TickStatus::Planned(Status::Solved) => {}
                s => unsolved.push((k, format!("{s:?}"))),
            }
            out.iterations
        })
        .collect();
    (its, unsolved)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    // Arguments in any order: a size index (0..=3; default every size), `f32` (default f64),
    // `flyable` (the missions under the flyable default's limits, not the paper's).
    let mut sizes: Vec<usize> = args[1..].iter().filter_map(|s| s.parse().ok()).collect();
    if sizes.is_empty() {
        sizes = (0..SIZES.len()).collect();
    }
    let f32_mode = args.iter().any(|s| s == "f32");
    let flyable = args.iter().any(|s| s == "flyable");
    for k in sizes {
        let limits = flyable.then(RobotLimits::flyable);
        let (cfg, inputs) = record_with(SIZES[k], 1, 200, limits);
        let (mut its, unsolved) = if f32_mode {
            replay(&cfg.cast::<f32>(), &cast_inputs::<f32>(&inputs))
        } else {
            replay(&cfg, &inputs)
        };
        its.sort_unstable();
        let total: u32 = its.iter().map(|&i| i as u32).sum();
        println!(
            "{}{} {}: {} ticks, iterations p50 {} p90 {} max {} total {}",
            SIZES[k],
            if flyable { " flyable" } else { "" },
            if f32_mode { "f32" } else { "f64" },
            its.len(),
            its[its.len() / 2],
            its[its.len() * 9 / 10],
            its[its.len() - 1],
            total
        );
        if !unsolved.is_empty() {
            println!("  not Solved (tick, status): {unsolved:?}");
        }
    }
}
