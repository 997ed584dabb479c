//! The solver on random instances: exact derivatives, KKT, local optimality, f32 vs f64,
//! bounded commands on every path.
#![allow(clippy::needless_range_loop)]

use nalgebra::Vector2;
use planner::problem::Problem;
use planner::solver::{Settings, Solver, Status};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vigil_test_support::derivatives::{objective_errors, rel_err};
use vigil_test_support::instances::{random_instance, random_size, Instance};

fn random_point_in_box(rng: &mut ChaCha8Rng, p: &Problem<f64>) -> Vec<f64> {
    (0..p.n_vars())
        .map(|k| rng.random_range(p.lower[k]..=p.upper[k]))
        .collect()
}

fn constraint_values(p: &Problem<f64>, u: &[f64]) -> Vec<f64> {
    let mut v = Vec::new();
    p.for_each_constraint(u, |_, g| v.push(g));
    v
}

/// Analytic gradients of the objective and of every constraint agree with central finite
/// differences on 1000 random instances to relative error ≤ 1e-6 (the objective's Hessian,
/// which only the solver's speed depends on, to ≤ 1e-5).
#[test]
fn analytic_gradients_match_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let h = 1e-6;
    let mut worst_obj: f64 = 0.0;
    let mut worst_con: f64 = 0.0;
    for case in 0..1000 {
        let inst = {
            let size = random_size(&mut rng);
            random_instance(&mut rng, size)
        };
        let p = &inst.problem;
        let n = p.n_vars();
        let u = random_point_in_box(&mut rng, p);
        let all: Vec<usize> = (0..n).collect();
        let e = objective_errors(p, &u, &all, &[case % n], h);
        assert!(e.value <= 1e-12, "case {case}: value {e:?}");
        assert!(
            e.hessian <= 1e-5,
            "case {case}: Hessian column {} relative error {:e}",
            case % n,
            e.hessian
        );
        worst_obj = worst_obj.max(e.gradient);
        assert!(
            e.gradient <= 1e-6,
            "case {case}: objective gradient relative error {:e}",
            e.gradient
        );
        // Constraint Jacobian, densely, from the local derivatives.
        let m = p.n_constraints();
        let mut jac = vec![vec![0.0; n]; m];
        let mut idx = 0;
        p.for_each_constraint_derivative(&u, |_, lc| {
            for (r, robot) in lc.robots.iter().take(lc.n_robots).enumerate() {
                jac[idx][2 * robot] += p.dt * lc.grad[2 * r];
                jac[idx][2 * robot + 1] += p.dt * lc.grad[2 * r + 1];
            }
            idx += 1;
        });
        assert_eq!(idx, m);
        let mut fd_jac = vec![vec![0.0; n]; m];
        for k in 0..n {
            let mut up = u.clone();
            let mut um = u.clone();
            up[k] += h;
            um[k] -= h;
            let (cp, cm) = (constraint_values(p, &up), constraint_values(p, &um));
            for c in 0..m {
                fd_jac[c][k] = (cp[c] - cm[c]) / (2.0 * h);
            }
        }
        for c in 0..m {
            let e = rel_err(&fd_jac[c], &jac[c], 1e-6);
            worst_con = worst_con.max(e);
            assert!(
                e <= 1e-6,
                "case {case}: constraint {c} gradient relative error {e:e}"
            );
        }
    }
    println!("worst relative gradient error: objective {worst_obj:e}, constraints {worst_con:e}");
}

/// The flyable formulation's constraints (the norm speed and acceleration bounds, the sensing
/// zones' barrier form, the braking-aware standoff with its stopping term, its target
/// velocities and recovery floor) against central differences: every constraint's gradient
/// to ≤ 1e-6 and its Hessian to ≤ 1e-5 relative error, on 400 random instances.
#[test]
fn flyable_constraint_derivatives_match_central_differences() {
    use planner::model::{RobotLimits, Standoff};
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let h = 1e-6;
    let mut worst: (f64, f64) = (0.0, 0.0);
    for case in 0..400 {
        let inst = {
            let size = random_size(&mut rng);
            random_instance(&mut rng, size)
        };
        let mut cfg = inst.cfg.clone();
        cfg.limits = RobotLimits::flyable();
        cfg.limits.standoff = Some(Standoff {
            distance: rng.random_range(0.2..1.0),
            eps: rng.random_range(0.02..0.3),
        });
        let terms: Vec<_> = inst
            .terms
            .iter()
            .map(|t| {
                let v = Vector2::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
                t.with_velocity(v, rng.random_range(0.0..0.2))
            })
            .collect();
        let mut p = Problem::new(&cfg, &inst.positions, inst.mask, &terms);
        let vel: Vec<Vector2<f64>> = (0..p.n_robots)
            .map(|_| Vector2::new(rng.random_range(-0.7..0.7), rng.random_range(-0.7..0.7)))
            .collect();
        p.set_velocities(&vel);
        let n = p.n_vars();
        let u = random_point_in_box(&mut rng, &p);
        // Dense Jacobian (in u) of every constraint, and each constraint's Hessian (in u).
        let dense = |u: &[f64]| {
            let mut jac = Vec::new();
            let mut hess = Vec::new();
            p.for_each_constraint_derivative(u, |_, lc| {
                let mut g = vec![0.0; n];
                let mut hm = vec![vec![0.0; n]; n];
                for (r, a) in lc.robots.iter().take(lc.n_robots).enumerate() {
                    for k in 0..2 {
                        g[2 * a + k] += p.dt * lc.grad[2 * r + k];
                        for (q, b) in lc.robots.iter().take(lc.n_robots).enumerate() {
                            for l in 0..2 {
                                hm[2 * a + k][2 * b + l] +=
                                    p.dt * p.dt * lc.hess[2 * r + k][2 * q + l];
                            }
                        }
                    }
                }
                jac.push(g);
                hess.push(hm);
            });
            (jac, hess)
        };
        let (jac, hess) = dense(&u);
        let m = jac.len();
        assert_eq!(m, p.n_constraints());
        let mut fd_jac = vec![vec![0.0; n]; m];
        for k in 0..n {
            let mut up = u.clone();
            let mut um = u.clone();
            up[k] += h;
            um[k] -= h;
            let (cp, cm) = (constraint_values(&p, &up), constraint_values(&p, &um));
            let (gp, gm) = (dense(&up).0, dense(&um).0);
            for c in 0..m {
                fd_jac[c][k] = (cp[c] - cm[c]) / (2.0 * h);
                let fd_col: Vec<f64> = (0..n).map(|r| (gp[c][r] - gm[c][r]) / (2.0 * h)).collect();
                let col: Vec<f64> = (0..n).map(|r| hess[c][r][k]).collect();
                let e = rel_err(&fd_col, &col, 1e-3);
                worst.1 = worst.1.max(e);
                assert!(
                    e <= 1e-5,
                    "case {case}: constraint {c} Hessian column {k} error {e:e}"
                );
            }
        }
        for c in 0..m {
            let e = rel_err(&fd_jac[c], &jac[c], 1e-6);
            worst.0 = worst.0.max(e);
            assert!(
                e <= 1e-6,
                "case {case}: constraint {c} gradient error {e:e}"
            );
        }
    }
    println!(
        "worst relative error: gradients {:e}, Hessians {:e}",
        worst.0, worst.1
    );
}

struct Outcome {
    solved: usize,
    limit: usize,
    /// Instances where a uniform sample beat the solution, and the solver, started from that
    /// sample, reached a second local minimum (nonconvexity, not a solver failure).
    other_minimum: usize,
}

/// Every returned command is finite and inside its box; Solved results meet the KKT tolerance
/// and every constraint; no feasible perturbation of a Solved result beats it, and a uniform
/// sample that does lies in another basin, whose own minimum the solver also finds.
fn check_instances(seed: u64, count: usize, samples: usize) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut solver = Solver::<f64>::new();
    let settings = Settings::default();
    let mut out = Outcome {
        solved: 0,
        limit: 0,
        other_minimum: 0,
    };
    for case in 0..count {
        let inst = {
            let size = random_size(&mut rng);
            random_instance(&mut rng, size)
        };
        let p = &inst.problem;
        let n = p.n_vars();
        let warm: Vec<f64> = if case % 2 == 0 {
            vec![0.0; n]
        } else {
            random_point_in_box(&mut rng, p)
        };
        let sol = solver.solve(p, &warm, &settings).expect("finite instance");
        let u = &sol.commands[..n];
        for k in 0..n {
            assert!(
                u[k].is_finite() && u[k] >= p.lower[k] && u[k] <= p.upper[k],
                "case {case}: command {k} = {}",
                u[k]
            );
        }
        match sol.status {
            Status::Solved => out.solved += 1,
            // Stopped short: the best feasible iterate.
            Status::IterationLimit
            | Status::Stalled
            | Status::NumericalFault
            | Status::BudgetExhausted => {
                out.limit += 1;
                assert!(
                    sol.min_constraint > 0.0,
                    "case {case}: {} iterate infeasible",
                    sol.status.as_str()
                );
                continue;
            }
            Status::Infeasible => panic!("case {case}: feasible instance reported Infeasible"),
        }
        assert!(
            sol.kkt_residual <= settings.tolerance,
            "case {case}: KKT {:e}",
            sol.kkt_residual
        );
        assert!(
            sol.min_constraint >= -1e-9,
            "case {case}: constraint {:e}",
            sol.min_constraint
        );
        // Local-optimality sanity check: perturbations of the solution at scales 1e-4..1e-1
        // of the box, and uniform samples in the box.
        let f_star = sol.objective;
        let mut better_far: Option<(f64, Vec<f64>)> = None;
        for s in 0..samples {
            let local = s % 2 == 1;
            let cand: Vec<f64> = if local {
                let scale = 10f64.powf(rng.random_range(-4.0..-1.0));
                (0..n)
                    .map(|k| {
                        let w = p.upper[k] - p.lower[k];
                        (u[k] + scale * w * rng.random_range(-1.0..1.0))
                            .clamp(p.lower[k], p.upper[k])
                    })
                    .collect()
            } else {
                random_point_in_box(&mut rng, p)
            };
            if p.min_constraint(&cand) < 0.0 {
                continue;
            }
            let f = p.objective(&cand);
            if f < f_star - 1e-6 * f_star.abs() {
                assert!(
                    !local,
                    "case {case}: a perturbation of the solution beats it: {f} < {f_star}"
                );
                if better_far.as_ref().is_none_or(|(b, _)| f < *b) {
                    better_far = Some((f, cand));
                }
            }
        }
        if let Some((f, cand)) = better_far {
            let other = solver.solve(p, &cand, &settings).unwrap();
            assert_eq!(
                other.status,
                Status::Solved,
                "case {case}: from the better sample"
            );
            assert!(
                other.objective <= f + 1e-12,
                "case {case}: from the better sample ({f}) the solver got {}",
                other.objective
            );
            let dist = (0..n)
                .map(|k| (other.commands[k] - u[k]).abs())
                .fold(0.0, f64::max);
            println!(
                "case {case}: second local minimum {:.6} vs {:.6} ({:.2e} relative), {dist:.3} m/s away",
                other.objective,
                f_star,
                (f_star - other.objective) / f_star
            );
            out.other_minimum += 1;
        }
    }
    out
}

/// ≥ 1000 random feasible instances (2–16 robots, 1–8 targets, 0–4 zones of each kind), each
/// checked against 10⁴ samples.
#[test]
fn random_feasible_instances_are_solved_to_kkt_and_locally_optimal() {
    let o = check_instances(7, 1000, 10_000);
    println!(
        "Solved {} IterationLimit {} second minimum {}",
        o.solved, o.limit, o.other_minimum
    );
    // The iteration cap is part of the contract; it must stay rare at the default cap.
    assert!(o.solved >= 990, "only {} of 1000 Solved", o.solved);
    // The trace objective is not convex: a few instances have a second, better local minimum
    // in another part of the box. They must stay rare.
    assert!(
        o.other_minimum <= 20,
        "{} instances with a better minimum elsewhere",
        o.other_minimum
    );
}

/// f32 and f64 agree on the commands to within 1e-3 m/s, and the f32 commands are feasible.
///
/// The f32 solver stops at a KKT residual of 1e-6 (its rounding floor is about 1e-7). Where
/// the optimum is so flat that a residual of 1e-6 does not pin the commands to 1e-3 m/s — a
/// robot whose motion barely changes any trace, with a small w2 — no f32 solver can agree
/// to 1e-3 m/s; there the test checks that the objectives agree instead. Flatness is measured
/// in f64 alone: the instance is well-conditioned when the f64 solutions at tolerances 1e-6
/// and 1e-9 are within 3e-4 m/s. Both solvers see identical (f32-rounded) inputs. On every
/// well-conditioned instance the commands agree to 1e-3 m/s (seen: 380 instances, worst
/// 3.7e-4 m/s).
#[test]
fn f32_and_f64_agree_and_f32_is_feasible() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut s64 = Solver::<f64>::new();
    let mut s32 = Solver::<f32>::new();
    let loose = Settings {
        tolerance: 1e-6,
        ..Settings::default()
    };
    let tight = Settings {
        tolerance: 1e-9,
        ..Settings::default()
    };
    let mut worst: f64 = 0.0;
    let mut worst_gap: f64 = 0.0;
    let (mut compared, mut flat, mut solved32) = (0, 0, 0);
    for case in 0..1000 {
        let inst: Instance = {
            let size = random_size(&mut rng);
            random_instance(&mut rng, size).rounded_to_f32()
        };
        let p64 = &inst.problem;
        let p32 = inst.problem_f32();
        let n = p64.n_vars();
        let zero = vec![0.0; n];
        let a = s64.solve(p64, &zero, &tight).unwrap();
        let b = s32
            .solve(&p32, &vec![0.0; n], &Settings::default())
            .unwrap();
        let u32_as_64: Vec<f64> = b.commands[..n].iter().map(|&x| x as f64).collect();
        // Feasible in f32, and in f64 to the rounding of an f32 command (1e-7 m/s · dt).
        assert!(
            b.min_constraint >= 0.0,
            "case {case}: f32 command infeasible in f32"
        );
        assert!(
            p64.min_constraint(&u32_as_64) >= -1e-5,
            "case {case}: f32 command infeasible in f64"
        );
        for k in 0..n {
            assert!(u32_as_64[k] >= p64.lower[k] - 1e-6 && u32_as_64[k] <= p64.upper[k] + 1e-6);
        }
        if b.status == Status::Solved {
            solved32 += 1;
        }
        if a.status != Status::Solved || b.status != Status::Solved {
            continue;
        }
        let gap = (p64.objective(&u32_as_64) - a.objective) / a.objective;
        worst_gap = worst_gap.max(gap);
        assert!(
            gap <= 1e-3,
            "case {case}: f32 objective worse by {gap:e} (relative)"
        );
        let l = s64.solve(p64, &zero, &loose).unwrap();
        let sensitivity = (0..n)
            .map(|k| (a.commands[k] - l.commands[k]).abs())
            .fold(0.0, f64::max);
        if sensitivity > 3e-4 {
            flat += 1;
            continue;
        }
        compared += 1;
        let d = (0..n)
            .map(|k| (a.commands[k] - u32_as_64[k]).abs())
            .fold(0.0, f64::max);
        worst = worst.max(d);
        assert!(
            d <= 1e-3,
            "case {case}: f32 and f64 commands differ by {d} m/s (f64 sensitivity {sensitivity:e})"
        );
    }
    println!(
        "f32 Solved {solved32}/1000; compared {compared}, flat {flat}, worst difference {worst:e} m/s, worst objective gap {worst_gap:e}"
    );
    assert!(solved32 >= 950, "f32 Solved only {solved32} of 1000");
    assert!(
        compared >= 300,
        "only {compared} well-conditioned instances compared"
    );
}

/// A robot starting deep inside a sensing zone's margin, too far in to get out in one tick:
/// the solver says Infeasible and the command reduces the violation.
#[test]
fn infeasible_start_reports_infeasible_and_reduces_violation() {
    use planner::model::{Config, SensingZone};
    let mut cfg = Config::<f64>::new(1, 0.1, 1.0);
    cfg.sensing_zones
        .push(SensingZone {
            mean: Vector2::new(0.0, 0.0),
            cov: nalgebra::Matrix2::identity() * 0.1,
            radius: 2.0,
            eps: 0.05,
        })
        .unwrap();
    let target =
        planner::problem::TargetTerm::new(Vector2::new(5.0, 0.0), nalgebra::Matrix2::identity())
            .unwrap();
    let p = Problem::new(&cfg, &[Vector2::new(0.5, 0.3)], u32::MAX, &[target]);
    let before = p.min_constraint(&[0.0, 0.0]);
    assert!(before < 0.0);
    let sol = Solver::new()
        .solve(&p, &[0.0, 0.0], &Settings::default())
        .unwrap();
    assert_eq!(sol.status, Status::Infeasible);
    assert!(
        sol.min_constraint > before + 0.05,
        "violation {before} -> {}",
        sol.min_constraint
    );
    // It moves straight away from the zone at full speed on both axes.
    assert!(
        sol.commands[0] > 0.99 && sol.commands[1] > 0.99,
        "{:?}",
        &sol.commands[..2]
    );
}

/// The iteration cap bounds the work: with a cap of 2 the solver stops at 2 and still returns
/// finite, in-box, feasible commands.
#[test]
fn iteration_cap_is_respected_and_the_iterate_is_feasible() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut solver = Solver::<f64>::new();
    let settings = Settings {
        max_iterations: 2,
        ..Settings::default()
    };
    let mut limited = 0;
    for _ in 0..200 {
        let inst = {
            let size = random_size(&mut rng);
            random_instance(&mut rng, size)
        };
        let p = &inst.problem;
        let sol = solver.solve(p, &vec![0.0; p.n_vars()], &settings).unwrap();
        assert!(sol.iterations <= 2);
        if matches!(
            sol.status,
            Status::IterationLimit | Status::Stalled | Status::NumericalFault
        ) {
            limited += 1;
            assert!(sol.min_constraint > 0.0);
            let f0 = p.objective(&vec![0.0; p.n_vars()]);
            assert!(sol.objective <= f0, "best iterate is worse than the start");
        }
    }
    assert!(
        limited > 100,
        "cap of 2 should stop most solves, stopped {limited}"
    );
}

/// The smoothing terms' gradient and Hessian (problem.rs, "The smoothing terms") agree with
/// central differences, on both sides of the reversal term's kink (b > 0 and b < 0; points
/// within 1e-4 of it are skipped, where a difference straddles the jump of its second
/// derivative).
#[test]
fn the_smoothing_terms_derivatives_match_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let h = 1e-6;
    let (mut reversing, mut checked) = (0, 0);
    for _ in 0..300 {
        let mut p = {
            let size = random_size(&mut rng);
            random_instance(&mut rng, size).problem
        };
        p.w_smooth = rng.random_range(0.0..0.1);
        p.w_reverse = rng.random_range(0.0..20.0);
        let v: Vec<Vector2<f64>> = (0..p.n_robots)
            .map(|_| Vector2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)))
            .collect();
        p.set_velocities(&v);
        let n = p.n_vars();
        let u = random_point_in_box(&mut rng, &p);
        let near_kink = (0..p.n_robots).any(|i| {
            let d = u[2 * i] * v[i].x + u[2 * i + 1] * v[i].y;
            d.abs() < 1e-4
        });
        if near_kink {
            continue;
        }
        reversing += (0..p.n_robots)
            .filter(|&i| u[2 * i] * v[i].x + u[2 * i + 1] * v[i].y < 0.0)
            .count();
        checked += 1;
        let all: Vec<usize> = (0..n).collect();
        objective_errors(&p, &u, &all, &all, h).assert_within_tolerances("smoothing terms");
    }
    assert!(
        checked > 250 && reversing > 100,
        "{checked} points, {reversing} reversing"
    );
}
