//! One planner tick (EKF update + solve, warm-started from the previous tick) in f64 and f32,
//! replaying a recorded closed-loop run (see `vigil_test_support::scenario`), under the
//! paper's limits (`tick_f64`, `tick_f32`) and the flyable default's (`flyable_f64`,
//! `flyable_f32`). Run: `cargo bench -p planner`.

use planner::model::RobotLimits;
use planner::tick::Planner;
use planner::Kernel;
use vigil_test_support::scenario::{cast_inputs, record_with, SIZES};

fn main() {
    divan::main();
}

const TICKS: usize = 200;

fn replay<F: Kernel>(bencher: divan::Bencher, size_index: usize, flyable: bool) {
    let limits = flyable.then(RobotLimits::flyable);
    let (cfg, inputs) = record_with(SIZES[size_index], 1, TICKS, limits);
    let inputs = cast_inputs::<F>(&inputs);
    let cfg = cfg.cast::<F>();
    let mut planner = Planner::new(cfg.clone()).unwrap();
    let mut k = 0;
    bencher.bench_local(|| {
        if k == inputs.len() {
            planner = Planner::new(cfg.clone()).unwrap();
            k = 0;
        }
        let out = planner.tick(divan::black_box(&inputs[k])).unwrap();
        k += 1;
        out.iterations
    });
}

#[divan::bench(args = [0, 1, 2, 3], name = "tick_f64", sample_count = 200, sample_size = 20)]
fn tick_f64(bencher: divan::Bencher, size: usize) {
    replay::<f64>(bencher, size, false);
}

#[divan::bench(args = [0, 1, 2, 3], name = "tick_f32", sample_count = 200, sample_size = 20)]
fn tick_f32(bencher: divan::Bencher, size: usize) {
    replay::<f32>(bencher, size, false);
}

#[divan::bench(args = [0, 1, 2, 3], name = "flyable_f64", sample_count = 200, sample_size = 20)]
fn flyable_f64(bencher: divan::Bencher, size: usize) {
    replay::<f64>(bencher, size, true);
}

#[divan::bench(args = [0, 1, 2, 3], name = "flyable_f32", sample_count = 200, sample_size = 20)]
fn flyable_f32(bencher: divan::Bencher, size: usize) {
    replay::<f32>(bencher, size, true);
}
