//! The peer bench (issue #15): vigil's interior point and OpEn 0.12 (PANOC inside an augmented
//! Lagrangian) on the same problems, in one process, with the same objective, constraints and
//! gradients (`planner::problem::Problem`: `objective_gradient`, the constraint gradients of
//! `for_each_constraint_derivative`), and the same tolerance.
//!
//! Two workloads:
//! - **closed loops** on the planner bench's missions (`vigil_test_support::scenario::mission`:
//!   the sizes 2r-2t-1s-0c … 16r-8t-4s-4c, targets circling, robots moved by vigil's commands),
//!   each tick's problem built from the targets' true positions with a fixed prior covariance
//!   (0.5 m² per axis; the planner bench's EKF is not replayed), each solver warm-started from its
//!   own previous answer (OpEn: commands and Lagrange multipliers);
//! - **random instances** (`vigil_test_support::instances::random_instance`, the IPOPT check's
//!   kind: feasible at zero), cold from zero.
//!
//! Per size it prints the per-solve wall time (median, p90) of each, the objective gap
//! `(f_OpEn − f_vigil)/|f_vigil|` (median and worst) and the worst violation of OpEn's answer
//! (`max(0, −min_k g_k)`; vigil's iterates are strictly feasible). Run:
//! `cargo run --release -p open-peer [-- TICKS INSTANCES]`.

use std::time::Instant;

use nalgebra::Vector2;
use optimization_engine::alm::{
    AlmCache, AlmFactory, AlmOptimizer, AlmProblem, NO_JACOBIAN_MAPPING, NO_MAPPING,
};
use optimization_engine::constraints::{BallInf, Rectangle};
use optimization_engine::panoc::PANOCCache;
use optimization_engine::SolverError;
use planner::problem::{Problem, TargetTerm};
use planner::solver::{Settings, Solver, Status};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vigil_test_support::instances::random_instance;
use vigil_test_support::instances::Size as InstanceSize;
use vigil_test_support::scenario::{mission, SIZES};

/// The tolerance of both solvers: vigil's KKT residual (its f64 default), OpEn's fixed-point
/// residual (ε) and constraint violation (δ).
const TOL: f64 = 1e-8;

/// One solve's figures.
struct Run {
    us: f64,
    objective: f64,
    violation: f64,
    converged: bool,
}

/// OpEn's state between the solves of one sequence: its last multipliers.
struct Peer {
    y: Option<Vec<f64>>,
}

/// The constraint values g(u).
fn values(p: &Problem<f64>, u: &[f64], out: &mut [f64]) {
    let mut k = 0;
    p.for_each_constraint(u, |_, g| {
        out[k] = g;
        k += 1;
    });
}

fn violation(p: &Problem<f64>, u: &[f64]) -> f64 {
    let mut v: f64 = 0.0;
    p.for_each_constraint(u, |_, g| v = v.max(-g));
    for (k, &uk) in u.iter().enumerate().take(p.n_vars()) {
        v = v.max(p.lower[k] - uk).max(uk - p.upper[k]);
    }
    v
}

impl Peer {
    /// OpEn on `p` from `u` (in place): min f(u) s.t. g(u) ∈ [0, ∞)^m (ALM), u in the box
    /// (PANOC's projection).
    fn solve(&mut self, p: &Problem<f64>, u: &mut [f64]) -> Run {
        let n = p.n_vars();
        let m = p.n_constraints();
        let dt = p.dt;
        let f = |u: &[f64], c: &mut f64| -> Result<(), SolverError> {
            *c = p.objective(u);
            Ok(())
        };
        let df = |u: &[f64], g: &mut [f64]| -> Result<(), SolverError> {
            p.objective_gradient(u, g);
            Ok(())
        };
        let f1 = |u: &[f64], out: &mut [f64]| -> Result<(), SolverError> {
            values(p, u, out);
            Ok(())
        };
        // J_F1(u)ᵀ d = Σ_k d_k ∇_u g_k, ∇_u = dt·∇_y.
        let jf1t = |u: &[f64], d: &[f64], out: &mut [f64]| -> Result<(), SolverError> {
            out.fill(0.0);
            let mut k = 0;
            p.for_each_constraint_derivative(u, |_, lc| {
                for r in 0..lc.n_robots {
                    let i = lc.robots[r];
                    out[2 * i] += dt * d[k] * lc.grad[2 * r];
                    out[2 * i + 1] += dt * d[k] * lc.grad[2 * r + 1];
                }
                k += 1;
            });
            Ok(())
        };
        let zeros = vec![0.0; m];
        let set_c = Rectangle::new(Some(&zeros[..]), None);
        let set_y = BallInf::new(None, 1e12);
        let bounds = Rectangle::new(Some(&p.lower[..n]), Some(&p.upper[..n]));
        let factory = AlmFactory::new(
            f,
            df,
            Some(f1),
            Some(jf1t),
            NO_MAPPING,
            NO_JACOBIAN_MAPPING,
            Some(set_c),
            0,
        );
        let problem = AlmProblem::new(
            bounds,
            Some(set_c),
            Some(set_y),
            |u: &[f64], xi: &[f64], c: &mut f64| factory.psi(u, xi, c),
            |u: &[f64], xi: &[f64], g: &mut [f64]| factory.d_psi(u, xi, g),
            Some(f1),
            NO_MAPPING,
            m,
            0,
        );
        let panoc = PANOCCache::new(n, TOL, 10);
        let mut cache = AlmCache::new(panoc, m, 0);
        let y0 = match &self.y {
            Some(y) if y.len() == m => y.clone(),
            _ => vec![0.0; m],
        };
        let mut opt = AlmOptimizer::new(&mut cache, problem)
            .with_delta_tolerance(TOL)
            .with_epsilon_tolerance(TOL)
            .with_max_outer_iterations(50)
            .with_max_inner_iterations(500)
            .with_initial_lagrange_multipliers(&y0);
        let t = Instant::now();
        let r = opt.solve(u);
        let us = t.elapsed().as_secs_f64() * 1e6;
        let converged = matches!(
            r.as_ref().map(|s| s.exit_status()),
            Ok(optimization_engine::core::ExitStatus::Converged)
        );
        if let Ok(s) = &r {
            self.y = s.lagrange_multipliers().clone();
        }
        Run {
            us,
            objective: p.objective(u),
            violation: violation(p, u),
            converged,
        }
    }
}

fn vigil(solver: &mut Solver<f64>, p: &Problem<f64>, u: &mut [f64], warm: bool) -> Run {
    let settings = Settings::<f64>::default();
    let t = Instant::now();
    let sol = if warm {
        solver.solve_warm(p, u, &settings)
    } else {
        solver.solve(p, u, &settings)
    };
    let us = t.elapsed().as_secs_f64() * 1e6;
    let sol = sol.expect("finite problem");
    let n = p.n_vars();
    u[..n].copy_from_slice(&sol.commands[..n]);
    Run {
        us,
        objective: sol.objective,
        violation: violation(p, u),
        converged: sol.status == Status::Solved,
    }
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn report(label: &str, ours: &[Run], peer: &[Run]) {
    let mut a: Vec<f64> = ours.iter().map(|r| r.us).collect();
    let mut b: Vec<f64> = peer.iter().map(|r| r.us).collect();
    let mut gaps: Vec<f64> = ours
        .iter()
        .zip(peer)
        .map(|(o, p)| (p.objective - o.objective) / o.objective.abs().max(1e-12))
        .collect();
    let (a50, a90) = (quantile(&mut a, 0.5), quantile(&mut a, 0.9));
    let (b50, b90) = (quantile(&mut b, 0.5), quantile(&mut b, 0.9));
    let gap50 = quantile(&mut gaps, 0.5);
    let gap_min = gaps[0];
    let viol = peer.iter().map(|r| r.violation).fold(0.0, f64::max);
    let viol_ours = ours.iter().map(|r| r.violation).fold(0.0, f64::max);
    let unconv = peer.iter().filter(|r| !r.converged).count();
    let unsolved = ours.iter().filter(|r| !r.converged).count();
    println!(
        "| {label} | {a50:.1} / {a90:.1} | {b50:.1} / {b90:.1} | {:.3} | {gap50:.1e} (most negative {gap_min:.1e}) | {viol:.1e} ({viol_ours:.0e}) | {unconv} of {} ({unsolved}) |",
        a50 / b50,
        peer.len()
    );
}

fn closed_loop(size_index: usize, ticks: usize) {
    let size = SIZES[size_index];
    let (cfg, mut robots, circles) = mission(size, 1);
    let mut solver = Solver::<f64>::new();
    let mut peer = Peer { y: None };
    let n = 2 * cfg.n_robots;
    let (mut u_ours, mut u_peer) = (vec![0.0; n], vec![0.0; n]);
    let (mut ours, mut theirs) = (Vec::new(), Vec::new());
    let cov = nalgebra::Matrix2::identity() * 0.5;
    for k in 0..ticks {
        let t = k as f64 * cfg.dt;
        let terms: Vec<TargetTerm<f64>> = circles
            .iter()
            .map(|(c, r, w)| {
                let mean = c + Vector2::new((w * t).cos(), (w * t).sin()) * *r;
                TargetTerm::new(mean, cov).expect("invertible")
            })
            .collect();
        let p = Problem::new(&cfg, &robots, u32::MAX, &terms);
        ours.push(vigil(&mut solver, &p, &mut u_ours, k > 0));
        theirs.push(peer.solve(&p, &mut u_peer));
        for (i, r) in robots.iter_mut().enumerate() {
            *r += Vector2::new(u_ours[2 * i], u_ours[2 * i + 1]) * cfg.dt;
        }
    }
    report(&format!("{size} closed loop"), &ours, &theirs);
}

fn random(size_index: usize, count: usize) {
    let s = SIZES[size_index];
    let mut rng = ChaCha8Rng::seed_from_u64(11 + size_index as u64);
    let mut solver = Solver::<f64>::new();
    let (mut ours, mut theirs) = (Vec::new(), Vec::new());
    for _ in 0..count {
        let inst = random_instance(
            &mut rng,
            InstanceSize {
                robots: s.0,
                targets: s.1,
                sensing: s.2,
                comm: s.3,
            },
        );
        let p = &inst.problem;
        let mut u = vec![0.0; p.n_vars()];
        ours.push(vigil(&mut solver, p, &mut u, false));
        let mut v = vec![0.0; p.n_vars()];
        theirs.push(Peer { y: None }.solve(p, &mut v));
    }
    report(&format!("{s} random, cold"), &ours, &theirs);
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("TICKS INSTANCES: numbers"))
        .collect();
    let ticks = args.first().copied().unwrap_or(200);
    let instances = args.get(1).copied().unwrap_or(20);
    println!("| workload | vigil µs p50 / p90 | OpEn µs p50 / p90 | vigil/OpEn (p50) | objective gap (OpEn − vigil)/|vigil| p50 | worst violation OpEn (vigil) | OpEn unconverged (vigil unsolved) |");
    println!("|---|---|---|---|---|---|---|");
    for s in 0..SIZES.len() {
        closed_loop(s, ticks);
    }
    for s in 0..SIZES.len() {
        random(s, instances);
    }
}
