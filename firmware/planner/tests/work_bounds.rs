//! Deterministic work counts: Newton iterations per tick in the closed-loop benchmark runs.
#[path = "../benches/scenario.rs"]
mod scenario;

use planner::tick::{Planner, TickStatus};
use scenario::{record, SIZES};

#[test]
fn iterations_per_tick_in_closed_loop() {
    for size in SIZES {
        let (cfg, inputs) = record(size, 1, 200);
        let mut planner = Planner::new(cfg).unwrap();
        let mut its: Vec<u16> = Vec::new();
        let mut statuses = std::collections::HashMap::new();
        for i in &inputs {
            let out = planner.tick(i).unwrap();
            its.push(out.iterations);
            *statuses.entry(format!("{:?}", out.status)).or_insert(0) += 1;
            let _ = TickStatus::SolverFault;
        }
        its.sort();
        println!(
            "{size}: p50 {} p90 {} max {} {:?}",
            its[its.len() / 2],
            its[its.len() * 9 / 10],
            its[its.len() - 1],
            statuses
        );
    }
}
