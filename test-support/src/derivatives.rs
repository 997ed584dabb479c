//! The objective's analytic derivatives against central differences, for the planner's
//! derivative tests (`solver_random.rs`, `rescue.rs`).

use planner::problem::{Problem, SymMatrix};

/// ‖a − b‖∞ / max(‖b‖∞, floor): the relative error of `a` against the reference `b`.
pub fn rel_err(a: &[f64], b: &[f64], floor: f64) -> f64 {
    let num = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    num / b.iter().map(|x| x.abs()).fold(floor, f64::max)
}

/// How far [`Problem::objective_derivatives`] is from central differences at one point.
#[derive(Clone, Copy, Debug)]
pub struct ObjectiveErrors {
    /// |f − objective(u)| / max(|f|, 1): the value the derivative pass returns against
    /// [`Problem::objective`].
    pub value: f64,
    /// [`rel_err`] of the gradient over the checked variables against
    /// `(f(u + h·e_k) − f(u − h·e_k)) / 2h`, floor 10⁻⁶.
    pub gradient: f64,
    /// The worst Hessian column's [`rel_err`] against the central difference of the gradient,
    /// over the checked columns (rows: the checked variables), floor 10⁻³.
    pub hessian: f64,
    /// The column of that worst error.
    pub hessian_column: usize,
}

impl ObjectiveErrors {
    /// Panics, naming `context`, unless the value agrees to 10⁻¹², the Hessian to 10⁻⁵ and the
    /// gradient to 10⁻⁶ (the planner's derivative tests' thresholds).
    pub fn assert_within_tolerances(&self, context: &str) {
        assert!(self.value <= 1e-12, "{context}: value {self:?}");
        assert!(
            self.hessian <= 1e-5,
            "{context}: Hessian column {} relative error {:e}",
            self.hessian_column,
            self.hessian
        );
        assert!(
            self.gradient <= 1e-6,
            "{context}: gradient relative error {:e}",
            self.gradient
        );
    }
}

/// Checks the objective's value, gradient and Hessian at `u` by central differences of step
/// `h`: the gradient's entries `vars` and the Hessian's columns `hess_cols` (both within the
/// problem's variables; variables not in `vars` are left out of the comparison, as the solver
/// never reads fixed variables' entries).
pub fn objective_errors(
    p: &Problem<f64>,
    u: &[f64],
    vars: &[usize],
    hess_cols: &[usize],
    h: f64,
) -> ObjectiveErrors {
    let n = p.n_vars();
    let mut grad = vec![0.0; n];
    let mut hess = SymMatrix::<f64>::zeros();
    let f = p.objective_derivatives(u, &mut grad, &mut hess);
    let value = (f - p.objective(u)).abs() / f.abs().max(1.0);
    let shifted = |k: usize, by: f64| {
        let mut v = u.to_vec();
        v[k] += by;
        v
    };
    let fd: Vec<f64> = vars
        .iter()
        .map(|&k| (p.objective(&shifted(k, h)) - p.objective(&shifted(k, -h))) / (2.0 * h))
        .collect();
    let exact: Vec<f64> = vars.iter().map(|&k| grad[k]).collect();
    let gradient = rel_err(&fd, &exact, 1e-6);
    let (mut hessian, mut hessian_column) = (0.0f64, 0);
    for &k in hess_cols {
        let (mut gp, mut gm) = (vec![0.0; n], vec![0.0; n]);
        let mut scratch = SymMatrix::<f64>::zeros();
        p.objective_derivatives(&shifted(k, h), &mut gp, &mut scratch);
        p.objective_derivatives(&shifted(k, -h), &mut gm, &mut scratch);
        let col: Vec<f64> = vars.iter().map(|&r| (gp[r] - gm[r]) / (2.0 * h)).collect();
        let exact: Vec<f64> = vars.iter().map(|&r| hess.get(r, k)).collect();
        let e = rel_err(&col, &exact, 1e-3);
        if e > hessian {
            (hessian, hessian_column) = (e, k);
        }
    }
    ObjectiveErrors {
        value,
        gradient,
        hessian,
        hessian_column,
    }
}
