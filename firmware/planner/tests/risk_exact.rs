//! The risk guarantee, checked by an independent method: for the commands the solver returns,
//! the exact probability that a sensing zone's centre lies within r of the robot's next
//! position is ≤ ε₁, and that a jammer lies within δ₂·c* is ≤ 1 − ε₂. The probability is a
//! 2-D integral of the zone centre's Gaussian density over the disc, by Gauss–Legendre
//! quadrature in the radius and the trapezoid rule (spectrally accurate for a periodic
//! integrand) in the angle.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{random_instance, Instance, Size};
use nalgebra::{Matrix2, Vector2};
use planner::solver::{Settings, Solver, Status};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Gauss–Legendre nodes and weights on [0, 1].
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        // Newton on P_n from the Chebyshev guess.
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out.push((0.5 * (x + 1.0), 0.5 * w));
    }
    out
}

/// P(‖X − y‖ ≤ b) for X ~ N(μ, Σ).
fn disc_probability(
    mu: &Vector2<f64>,
    cov: &Matrix2<f64>,
    y: &Vector2<f64>,
    b: f64,
    gl: &[(f64, f64)],
) -> f64 {
    let inv = cov.try_inverse().unwrap();
    let norm = 1.0 / (2.0 * std::f64::consts::PI * cov.determinant().sqrt());
    let n_theta = 256;
    let mut total = 0.0;
    for &(t, w) in gl {
        let rho = b * t;
        let mut ring = 0.0;
        for k in 0..n_theta {
            let th = 2.0 * std::f64::consts::PI * k as f64 / n_theta as f64;
            let d = y + Vector2::new(th.cos(), th.sin()) * rho - mu;
            ring += (-0.5 * (d.transpose() * inv * d)[0]).exp();
        }
        total += w * b * rho * ring * 2.0 * std::f64::consts::PI / n_theta as f64;
    }
    norm * total
}

#[test]
fn quadrature_matches_closed_form_and_monte_carlo() {
    let gl = gauss_legendre(64);
    // Centred isotropic: Rayleigh, P = 1 − exp(−b²/2σ²).
    let s2 = 0.3;
    for b in [0.1, 0.5, 1.0, 2.0] {
        let p = disc_probability(
            &Vector2::zeros(),
            &(Matrix2::identity() * s2),
            &Vector2::zeros(),
            b,
            &gl,
        );
        let want = 1.0 - (-b * b / (2.0 * s2)).exp();
        assert!((p - want).abs() < 1e-10, "b {b}: {p} vs {want}");
    }
    // Off-centre, correlated: 10⁶ Monte Carlo samples (standard error ≤ 5e-4).
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mu = Vector2::new(1.0, -0.5);
    let cov = Matrix2::new(0.4, 0.15, 0.15, 0.2);
    let l = cov.cholesky().unwrap().l();
    let y = Vector2::new(0.4, 0.1);
    let b = 0.8;
    let n = 1_000_000;
    let mut hits = 0;
    for _ in 0..n {
        let z = Vector2::new(
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
        );
        if (mu + l * z - y).norm() <= b {
            hits += 1;
        }
    }
    let mc = hits as f64 / n as f64;
    let q = disc_probability(&mu, &cov, &y, b, &gl);
    assert!(
        (mc - q).abs() < 2.5e-3,
        "quadrature {q} vs Monte Carlo {mc}"
    );
}

/// Moves robots to just outside a zone's margin with a target on the far side, so that the
/// risk constraints are active at the solution. Keeps the instance only if zero is still
/// strictly feasible.
fn near_zones(rng: &mut ChaCha8Rng, inst: Instance) -> Instance {
    loop {
        let mut positions = inst.positions.clone();
        let mut terms = inst.terms.clone();
        for (i, pos) in positions.iter_mut().enumerate() {
            let zones: Vec<(Vector2<f64>, Matrix2<f64>, f64)> = inst
                .cfg
                .sensing_zones
                .iter()
                .map(|z| (z.mean, z.cov, z.radius))
                .chain(inst.cfg.comm_zones.iter().map(|z| (z.mean, z.cov, 1.0)))
                .collect();
            let (mean, cov, r) = zones[rng.random_range(0..zones.len())];
            let th: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let dir = Vector2::new(th.cos(), th.sin());
            let sigma = cov.symmetric_eigenvalues().max().sqrt();
            *pos = mean + dir * (r + 3.0 * sigma + rng.random_range(0.02..0.3));
            if i < terms.len() {
                terms[i].mean = mean - dir * 2.5;
            }
        }
        let cand = Instance::new(inst.cfg.clone(), positions, inst.mask, terms);
        if cand
            .problem
            .min_constraint(&vec![0.0; cand.problem.n_vars()])
            >= 0.005
        {
            return cand;
        }
    }
}

#[test]
fn exact_risk_of_returned_commands_is_below_epsilon() {
    let gl = gauss_legendre(64);
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut solver = Solver::<f64>::new();
    let (mut checked, mut tight) = (0, 0);
    let mut worst_ratio: f64 = 0.0;
    let mut statuses = std::collections::HashMap::new();
    for case in 0..600 {
        let size = Size {
            robots: rng.random_range(2..=8),
            targets: rng.random_range(1..=4),
            sensing: rng.random_range(1..=3),
            comm: rng.random_range(0..=2),
        };
        let base = random_instance(&mut rng, size);
        let inst = near_zones(&mut rng, base);
        let p = &inst.problem;
        let n = p.n_vars();
        let sol = solver
            .solve(p, &vec![0.0; n], &Settings::default())
            .unwrap();
        *statuses.entry(sol.status).or_insert(0) += 1;
        if sol.status != Status::Solved {
            continue;
        }
        let u = &sol.commands[..n];
        let y: Vec<Vector2<f64>> = (0..p.n_robots).map(|i| p.next_position(u, i)).collect();
        for i in 0..p.n_robots {
            for (l, z) in inst.cfg.sensing_zones.iter().enumerate() {
                let margin = p.sensing[l].term(&y[i]) - z.radius;
                if margin > 0.5 {
                    continue; // far away: the probability is negligible, skip the quadrature
                }
                let exact = disc_probability(&z.mean, &z.cov, &y[i], z.radius, &gl);
                checked += 1;
                tight += (margin < 1e-4) as usize;
                worst_ratio = worst_ratio.max(exact / z.eps);
                assert!(
                    exact <= z.eps + 1e-9,
                    "case {case}: robot {i} sensing zone {l}: {exact} > ε₁ = {}",
                    z.eps
                );
            }
            let c_star = (0..p.n_robots)
                .filter(|&j| p.neighbours[i] & (1 << j) != 0)
                .map(|j| (y[i] - y[j]).norm())
                .fold(None, |m: Option<f64>, c| Some(m.map_or(c, |m| m.max(c))));
            let Some(c_star) = c_star else { continue };
            for (k, z) in inst.cfg.comm_zones.iter().enumerate() {
                let b = z.delta * c_star;
                let margin = p.comm[k].term(&y[i]) - b;
                if margin > 0.5 {
                    continue;
                }
                let exact = disc_probability(&z.mean, &z.cov, &y[i], b, &gl);
                checked += 1;
                tight += (margin < 1e-4) as usize;
                worst_ratio = worst_ratio.max(exact / (1.0 - z.eps));
                assert!(
                    exact <= 1.0 - z.eps + 1e-9,
                    "case {case}: robot {i} comm zone {k}: {exact} > 1 − ε₂"
                );
            }
        }
    }
    println!("{statuses:?}");
    println!("checked {checked} robot-zone pairs, {tight} with an active constraint; worst exact/ε = {worst_ratio:.3}");
    assert!(
        checked >= 250 && tight >= 30,
        "too few near or active constraints: {checked}, {tight}"
    );
}
