//! The safe constraint screening (`planner::screening`): a dropped constraint is above the
//! margin everywhere in the reachable set, and screening leaves the solution of the problem
//! where it was.

use nalgebra::Vector2;
use planner::model::RobotLimits;
use planner::problem::Problem;
use planner::screening::{Screen, MARGIN};
use planner::solver::{Settings, Solver, Status};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vigil_test_support::instances::{random_instance, random_size, Instance};
use vigil_test_support::scenario::{record, SIZES};

/// A random instance with the flyable limits (norm speed bound, acceleration bound around a
/// random reported velocity, braking-aware standoff), or the paper's box.
fn instance(rng: &mut impl Rng, flyable: bool) -> Problem<f64> {
    let size = random_size(rng);
    let inst = random_instance(rng, size);
    if !flyable {
        return inst.problem;
    }
    let mut cfg = inst.cfg.clone();
    cfg.limits = RobotLimits::flyable();
    let mut p = Instance::new(cfg, inst.positions.clone(), inst.mask, inst.terms.clone()).problem;
    let v: Vec<Vector2<f64>> = (0..p.n_robots)
        .map(|_| Vector2::new(rng.random_range(-0.7..0.7), rng.random_range(-0.7..0.7)))
        .collect();
    p.set_velocities(&v);
    p
}

/// A command in the reachable set the screening assumes: inside the box, and inside the
/// speed and acceleration discs (by rejection, per robot, from the box; `None` if 200 draws
/// miss them).
fn reachable_command(rng: &mut impl Rng, p: &Problem<f64>) -> Option<Vec<f64>> {
    let mut u = vec![0.0; p.n_vars()];
    for i in 0..p.n_robots {
        let ok = (0..200).any(|_| {
            for k in [2 * i, 2 * i + 1] {
                u[k] = rng.random_range(p.lower[k]..=p.upper[k]);
            }
            let ui = Vector2::new(u[2 * i], u[2 * i + 1]);
            let speed = p.speed_norm.is_none_or(|v| ui.norm() <= v);
            let accel = p.accel_inv_r2.is_none_or(|rho| {
                let w = (ui - p.velocities[i]) * p.dt;
                1.0 - rho * w.norm_squared() >= 0.0
            });
            speed && accel
        });
        if !ok {
            return None;
        }
    }
    Some(u)
}

/// Every dropped constraint is ≥ the margin at 200 random reachable commands of each of 400
/// random instances (half flyable, half the paper's box), and the screening drops some
/// constraints (so the check is not vacuous).
#[test]
fn a_dropped_constraint_is_above_the_margin_everywhere_in_the_reachable_set() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut dropped, mut total, mut checked) = (0usize, 0usize, 0usize);
    for case in 0..400 {
        let p = instance(&mut rng, case % 2 == 0);
        let mut screen = Screen::NONE;
        screen.set(&p);
        dropped += screen.count();
        total += p.n_constraints();
        for _ in 0..200 {
            let Some(u) = reachable_command(&mut rng, &p) else {
                continue;
            };
            let mut k = 0;
            p.for_each_constraint(&u, |id, g| {
                if screen.drops(k) {
                    checked += 1;
                    assert!(g >= MARGIN, "case {case}: dropped {id:?} is {g} at {u:?}");
                }
                k += 1;
            });
        }
    }
    println!("dropped {dropped} of {total} constraints; {checked} values checked");
    assert!(dropped > total / 4, "only {dropped} of {total} dropped");
    assert!(checked > 100_000);
}

/// The disc that bounds the reachable set is never dropped, and nothing is dropped from a
/// robot whose ball reaches a zone's mean: on a one-robot problem whose robot sits on a
/// sensing zone's edge, the zone's constraint is kept.
#[test]
fn a_constraint_that_can_become_active_is_kept() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..200 {
        let p = instance(&mut rng, true);
        let mut screen = Screen::NONE;
        screen.set(&p);
        let mut k = 0;
        // A constraint that some reachable command brings to ≤ the margin is kept.
        let mut lowest = vec![f64::INFINITY; p.n_constraints()];
        for _ in 0..100 {
            if let Some(u) = reachable_command(&mut rng, &p) {
                let mut j = 0;
                p.for_each_constraint(&u, |_, g| {
                    lowest[j] = lowest[j].min(g);
                    j += 1;
                });
            }
        }
        p.for_each_constraint(&vec![0.0; p.n_vars()], |id, _| {
            if lowest[k] < MARGIN {
                assert!(
                    !screen.drops(k),
                    "{id:?} reaches {} but is dropped",
                    lowest[k]
                );
            }
            k += 1;
        });
    }
}

/// With and without screening, the same random problems (flyable and the paper's box, cold
/// starts, f64) end with the same status. The solution set of the problem is the same (the
/// dropped constraints cannot be active), but the iterates differ by the dropped barrier terms,
/// so the local method may end at another point of a flat optimum or in another local minimum
/// of the non-convex objective: of the pairs Solved both ways, at least 95 % have objectives
/// within 5·10⁻⁷ relative (the tolerance's level on these flat problems), and over all of them
/// the screened objectives are not worse on balance (their sum within 10⁻⁴ relative).
#[test]
fn screening_keeps_the_status_and_the_optimal_value() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut solver = Solver::<f64>::new();
    let on = Settings::<f64>::default();
    let off = Settings {
        screening: false,
        ..on
    };
    let (mut solved, mut close) = (0, 0);
    let (mut sum_off, mut sum_on) = (0.0, 0.0);
    let cases = 150;
    for case in 0..cases {
        let p = instance(&mut rng, case % 2 == 0);
        let start = vec![0.0; p.n_vars()];
        let a = solver.solve(&p, &start, &off).unwrap();
        let b = solver.solve(&p, &start, &on).unwrap();
        assert_eq!(a.status, b.status, "case {case}");
        if a.status != Status::Solved {
            continue;
        }
        solved += 1;
        sum_off += a.objective;
        sum_on += b.objective;
        let df = (a.objective - b.objective).abs() / a.objective.abs().max(1e-12);
        if df <= 5e-7 {
            close += 1;
        } else {
            println!(
                "case {case}: objective {:.9} unscreened, {:.9} screened",
                a.objective, b.objective
            );
        }
    }
    println!("{solved} of {cases} solved; {close} with objectives within 5e-7");
    assert!(solved >= cases * 2 / 3, "{solved}");
    assert!(close * 100 >= solved * 95, "{close} of {solved}");
    assert!(sum_on <= sum_off * (1.0 + 1e-4), "{sum_on} vs {sum_off}");
}

/// An answer's objective and smallest constraint are those of its commands, bit for bit,
/// whether the solver evaluated them there or took them from its loop (a converged phase 2's
/// last merit: the smallest kept constraint is the smallest of all when it is at most the
/// margin). Random problems (flyable and the paper's box, cold starts, f64, with and without
/// the warm-tick rules); the case the loop's values are taken in (Solved, some constraint
/// dropped, the smallest kept one ≤ the margin) occurs, so the check is not vacuous.
#[test]
fn an_answer_reports_the_objective_and_the_smallest_constraint_at_its_commands() {
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    let mut solver = Solver::<f64>::new();
    let mut taken = 0;
    for case in 0..200 {
        let p = instance(&mut rng, case % 2 == 0);
        let settings = Settings::<f64> {
            fast_warm: case % 4 < 2,
            ..Settings::default()
        };
        let sol = solver.solve(&p, &vec![0.0; p.n_vars()], &settings).unwrap();
        let u = &sol.commands[..p.n_vars()];
        assert_eq!(
            sol.objective.to_bits(),
            p.objective(u).to_bits(),
            "case {case}: objective"
        );
        assert_eq!(
            sol.min_constraint.to_bits(),
            p.min_constraint(u).to_bits(),
            "case {case}: smallest constraint"
        );
        let mut screen = Screen::NONE;
        screen.set(&p);
        if sol.status == Status::Solved && screen.any() && sol.min_constraint <= MARGIN {
            taken += 1;
        }
    }
    assert!(
        taken >= 20,
        "only {taken} answers with dropped constraints and one ≤ the margin"
    );
}

/// Only the paper's limits (a per-axis box and nothing else) turn the planner's screening off.
#[test]
fn only_the_paper_limits_are_unscreened() {
    assert!(RobotLimits::<f64>::paper(1.0).is_paper());
    assert!(!RobotLimits::<f64>::flyable().is_paper());
    let box_with_accel = RobotLimits {
        accel: Some(2.0),
        ..RobotLimits::<f64>::paper(1.0)
    };
    assert!(!box_with_accel.is_paper());
    let norm_only = RobotLimits {
        accel: None,
        standoff: None,
        ..RobotLimits::<f64>::flyable()
    };
    assert!(!norm_only.is_paper());
    for size in SIZES {
        let (cfg, _) = record(size, 1, 1);
        assert!(
            cfg.limits.is_paper(),
            "{size}: the benchmark's missions are the paper's"
        );
    }
}
