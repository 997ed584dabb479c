//! Random problem instances shared by the planner's integration tests.
#![allow(dead_code)]
#![allow(
    clippy::cast_possible_truncation,
    reason = "rounding to f32 is the point: instances the f32 planner holds exactly"
)]

use nalgebra::{Matrix2, Vector2, Vector4};
use planner::model::{CommZone, Config, ControlCost, SensingZone, TargetPrior};
use planner::problem::{Problem, TargetTerm};
use rand::{Rng, RngExt};

/// The size of a random instance.
#[derive(Clone, Copy, Debug)]
pub struct Size {
    /// Robots.
    pub robots: usize,
    /// Targets.
    pub targets: usize,
    /// Sensing zones.
    pub sensing: usize,
    /// Communication zones.
    pub comm: usize,
}

/// A random size: 2–16 robots, 1–8 targets, up to 4 sensing and 4 communication zones.
pub fn random_size(rng: &mut impl Rng) -> Size {
    Size {
        robots: rng.random_range(2..=16),
        targets: rng.random_range(1..=8),
        sensing: rng.random_range(0..=4),
        comm: rng.random_range(0..=4),
    }
}

fn random_cov(rng: &mut impl Rng, lo: f64, hi: f64) -> Matrix2<f64> {
    let a = rng.random_range(lo..hi);
    let b = rng.random_range(lo..hi);
    let c = rng.random_range(-0.8..0.8) * (a * b).sqrt();
    Matrix2::new(a, c, c, b)
}

/// A problem instance with the ingredients it was built from.
pub struct Instance {
    /// The mission.
    pub cfg: Config<f64>,
    /// The robots' current positions (m).
    pub positions: Vec<Vector2<f64>>,
    /// The sensing mask: bit i set when robot i's sensor works.
    pub mask: u32,
    /// The targets' objective terms.
    pub terms: Vec<TargetTerm<f64>>,
    /// The problem built from the above.
    pub problem: Problem<f64>,
}

impl Instance {
    /// Builds the problem from its ingredients.
    pub fn new(
        cfg: Config<f64>,
        positions: Vec<Vector2<f64>>,
        mask: u32,
        terms: Vec<TargetTerm<f64>>,
    ) -> Self {
        let problem = Problem::new(&cfg, &positions, mask, &terms);
        Self {
            cfg,
            positions,
            mask,
            terms,
            problem,
        }
    }

    /// The same instance with every input rounded to f32 (still in f64), so an f64 and an f32
    /// solve see identical numbers.
    pub fn rounded_to_f32(&self) -> Instance {
        let r = |x: f64| x as f32 as f64;
        let cfg: Config<f64> = self.cfg.cast::<f32>().cast();
        let positions = self.positions.iter().map(|p| p.map(r)).collect();
        let terms = self
            .terms
            .iter()
            .map(|t| TargetTerm {
                mean: t.mean.map(r),
                position_cov: t.position_cov.map(r),
                prior_info: t.prior_info.map(r),
                velocity: t.velocity.map(r),
                velocity_var: r(t.velocity_var),
            })
            .collect();
        Instance::new(cfg, positions, self.mask, terms)
    }

    /// The same instance in f32.
    pub fn problem_f32(&self) -> Problem<f32> {
        let positions: Vec<Vector2<f32>> = self.positions.iter().map(|p| p.cast()).collect();
        let terms: Vec<TargetTerm<f32>> = self
            .terms
            .iter()
            .map(|t| TargetTerm {
                mean: t.mean.cast(),
                position_cov: t.position_cov.cast(),
                prior_info: t.prior_info.cast(),
                velocity: t.velocity.cast(),
                velocity_var: t.velocity_var as f32,
            })
            .collect();
        Problem::new(&self.cfg.cast(), &positions, self.mask, &terms)
    }
}

/// A random instance whose zero command is strictly feasible (every constraint ≥ 0.02), so a
/// feasible point exists. Robots, targets and zones live in a 12 m square.
pub fn random_instance(rng: &mut impl Rng, size: Size) -> Instance {
    loop {
        let mut cfg = Config::<f64>::new(size.robots, 0.1, rng.random_range(0.5..2.0));
        cfg.w_trace = 1.0;
        cfg.w_control = 10f64.powf(rng.random_range(-5.0..-2.0));
        if rng.random_bool(0.3) {
            cfg.control = ControlCost::Squared;
        }
        cfg.comm_range = rng.random_range(2.0..8.0);
        cfg.min_separation = rng.random_range(0.1..0.5);
        let span = 6.0;
        for _ in 0..size.sensing {
            cfg.sensing_zones
                .push(SensingZone {
                    mean: Vector2::new(
                        rng.random_range(-span..span),
                        rng.random_range(-span..span),
                    ),
                    cov: random_cov(rng, 0.01, 0.3),
                    radius: rng.random_range(0.3..1.5),
                    eps: rng.random_range(0.02..0.45),
                })
                .unwrap();
        }
        for _ in 0..size.comm {
            cfg.comm_zones
                .push(CommZone {
                    mean: Vector2::new(
                        rng.random_range(-span..span),
                        rng.random_range(-span..span),
                    ),
                    cov: random_cov(rng, 0.01, 0.3),
                    delta: rng.random_range(0.2..1.5),
                    eps: rng.random_range(0.55..0.98),
                })
                .unwrap();
        }
        let mut terms = Vec::new();
        for _ in 0..size.targets {
            let mean = Vector2::new(rng.random_range(-span..span), rng.random_range(-span..span));
            let cov = random_cov(rng, 0.05, 2.0);
            cfg.targets
                .push(TargetPrior {
                    mean: Vector4::new(mean.x, mean.y, 0.0, 0.0),
                    cov: nalgebra::Matrix4::identity(),
                })
                .unwrap();
            terms.push(TargetTerm::new(mean, cov).unwrap());
        }
        assert_eq!(cfg.validate(), Ok(()));
        for _attempt in 0..50 {
            let positions: Vec<Vector2<f64>> = (0..size.robots)
                .map(|_| Vector2::new(rng.random_range(-span..span), rng.random_range(-span..span)))
                .collect();
            let mask = if rng.random_bool(0.2) {
                rng.random::<u32>() | 1
            } else {
                u32::MAX
            };
            let p = Problem::new(&cfg, &positions, mask, &terms);
            if p.min_constraint(&vec![0.0; p.n_vars()]) >= 0.02 {
                return Instance::new(cfg, positions, mask, terms);
            }
        }
    }
}
