//! The range–bearing sensor: its measurement function, Jacobian and information, shared by the
//! EKF update ([`crate::ekf`]) and the planning objective ([`crate::problem`]).
//!
//! # Geometry (as in the authors' code)
//! For a robot at `y` and a target at `t`, let `p = y − t`, `s = ‖p‖² + 1e-4` and `d = √s`.
//! The measurement is `h = [‖t − y‖, atan2(t_y − y_y, t_x − y_x)]`; its Jacobian with respect
//! to the target position is
//!
//! ```text
//! H = [ −pᵀ/d ; (Rp)ᵀ/s ],   R = [[0, 1], [−1, 0]],  so Rp = q = (p_y, −p_x).
//! ```
//!
//! The noise covariance shrinks with distance through its inverse (the information)
//! `R⁻¹(d) = diag(a(d), b(d))`, `a(d) = pr·e^(−sr·d) + 1e-4`, `b(d) = pb·e^(−sb·d) + 1e-4`.
//!
//! # Information of one measurement, and its derivatives
//! The information a robot adds to the target's position block is
//!
//! ```text
//! S(p) = Hᵀ R⁻¹ H = α(s)·p pᵀ + β(s)·q qᵀ,    α(s) = a(√s)/s,   β(s) = b(√s)/s².
//! ```
//!
//! With `e_a = pr·e^(−sr·√s)`, `e_b = pb·e^(−sb·√s)` and `∂s/∂p_k = 2p_k`:
//!
//! ```text
//! α'  = −(sr/2)·e_a·s^(−3/2) − a·s^(−2)
//! α'' = (sr²/4)·e_a·s^(−2) + (5sr/4)·e_a·s^(−5/2) + 2a·s^(−3)
//! β'  = −(sb/2)·e_b·s^(−5/2) − 2b·s^(−3)
//! β'' = (sb²/4)·e_b·s^(−3) + (9sb/4)·e_b·s^(−7/2) + 6b·s^(−4)
//! ```
//!
//! and, writing `{a, b} = a bᵀ + b aᵀ`, `e_k` the unit vectors and `r_k = R e_k`,
//!
//! ```text
//! ∂_k S     = 2α' p_k ppᵀ + α{e_k, p} + 2β' p_k qqᵀ + β{r_k, q}
//! ∂_k ∂_l S = 4α'' p_k p_l ppᵀ + 2α' δ_kl ppᵀ + 2α' p_k {e_l, p} + 2α' p_l {e_k, p} + α{e_k, e_l}
//!           + (the same with β, q, r_k in place of α, p, e_k).
//! ```
//!
//! These are checked against central finite differences in the tests.

use nalgebra::{Matrix2, Vector2};

use crate::model::SensorModel;
use crate::Real;

/// The 1e-4 (m²) inside `d = √(‖p‖² + 1e-4)`, which keeps the geometry finite when a robot
/// sits on a target.
pub const GEOMETRY_EPS: f64 = 1e-4;
/// The 1e-4 information floor added to both diagonal entries of R⁻¹(d).
pub const INFORMATION_FLOOR: f64 = 1e-4;

/// R⁻¹(d) = diag(range information, bearing information) at distance `d` (m).
#[inline]
pub fn information<F: Real>(model: &SensorModel<F>, d: F) -> (F, F) {
    let floor = F::lit(INFORMATION_FLOOR);
    let (a, b) = decays(model, d);
    (model.range_peak * a + floor, model.bearing_peak * b + floor)
}

/// `(e^(−range_shape·d), e^(−bearing_shape·d))`: one exponential when the two shapes are equal
/// (the default sensor's and every built-in scenario's), the same values bit for bit, half the
/// `exp` calls of the objective's passes (fig3 under QEMU: docs/PERFORMANCE.md).
#[inline(always)]
fn decays<F: Real>(model: &SensorModel<F>, d: F) -> (F, F) {
    let a = (-model.range_shape * d).exp();
    let b = if model.bearing_shape == model.range_shape {
        a
    } else {
        (-model.bearing_shape * d).exp()
    };
    (a, b)
}

/// Predicted measurement [range (m), bearing (rad)] of a target at `target` from `robot`.
#[inline]
pub fn predict<F: Real>(robot: &Vector2<F>, target: &Vector2<F>) -> Vector2<F> {
    let r = target - robot;
    Vector2::new(r.norm_squared().root(), r.y.atan2(r.x))
}

/// The Jacobian rows (range, bearing) with respect to the target position, for `p = y − t`.
#[inline]
pub fn jacobian<F: Real>(p: &Vector2<F>) -> (Vector2<F>, Vector2<F>) {
    let s = p.norm_squared() + F::lit(GEOMETRY_EPS);
    let d = s.root();
    (-p / d, Vector2::new(p.y, -p.x) / s)
}

/// S(p) = Hᵀ R⁻¹ H, the position information one measurement from `p = y − t` adds.
#[inline]
pub fn information_matrix<F: Real>(model: &SensorModel<F>, p: &Vector2<F>) -> Matrix2<F> {
    let s = p.norm_squared() + F::lit(GEOMETRY_EPS);
    let (a, b) = information(model, s.root());
    let q = Vector2::new(p.y, -p.x);
    p * p.transpose() * (a / s) + q * q.transpose() * (b / (s * s))
}

/// S(p) with its first and second derivatives with respect to p (see the module docs).
#[derive(Clone, Copy, Debug)]
pub struct InformationDerivatives<F: Real> {
    /// S(p) itself.
    pub s: Matrix2<F>,
    /// ∂S/∂p_x, ∂S/∂p_y.
    pub d: [Matrix2<F>; 2],
    /// ∂²S/∂p_x², ∂²S/∂p_x∂p_y, ∂²S/∂p_y².
    pub dd: [Matrix2<F>; 3],
}

#[inline]
fn sym_outer<F: Real>(a: &Vector2<F>, b: &Vector2<F>) -> Matrix2<F> {
    let m = a * b.transpose();
    m + m.transpose()
}

/// The scalar parts of `S(p) = α(s)·ppᵀ + β(s)·qqᵀ` at one p, and their s-derivatives
/// (see the module docs). Everything else about S is built from these.
#[derive(Clone, Copy, Debug)]
pub struct InformationCoefficients<F: Real> {
    /// p = y − t, the robot relative to the target (m).
    pub p: Vector2<F>,
    /// q = Rp = (p_y, −p_x).
    pub q: Vector2<F>,
    /// α(s) = a(√s)/s.
    pub alpha: F,
    /// α'(s) = dα/ds.
    pub alpha1: F,
    /// α''(s) = d²α/ds².
    pub alpha2: F,
    /// β(s) = b(√s)/s².
    pub beta: F,
    /// β'(s) = dβ/ds.
    pub beta1: F,
    /// β''(s) = d²β/ds².
    pub beta2: F,
}

/// α, α', α'', β, β', β'' at p (two exponentials).
pub fn information_coefficients<F: Real>(
    model: &SensorModel<F>,
    p: &Vector2<F>,
) -> InformationCoefficients<F> {
    let two = F::lit(2.0);
    let half = F::lit(0.5);
    let s = p.norm_squared() + F::lit(GEOMETRY_EPS);
    let rho = s.root();
    let floor = F::lit(INFORMATION_FLOOR);
    let (sr, sb) = (model.range_shape, model.bearing_shape);
    let (decay_a, decay_b) = decays(model, rho);
    let (e_a, e_b) = (model.range_peak * decay_a, model.bearing_peak * decay_b);
    let (a, b) = (e_a + floor, e_b + floor);
    let s_inv = F::one() / s;
    let s2 = s_inv * s_inv; // s^(-2)
    let s3 = s2 * s_inv;
    let s4 = s2 * s2;
    InformationCoefficients {
        p: *p,
        q: Vector2::new(p.y, -p.x),
        alpha: a * s_inv,
        alpha1: -half * sr * e_a * s_inv / rho - a * s2,
        alpha2: F::lit(0.25) * sr * sr * e_a * s2
            + F::lit(1.25) * sr * e_a * s2 / rho
            + two * a * s3,
        beta: b * s2,
        beta1: -half * sb * e_b * s2 / rho - two * b * s3,
        beta2: F::lit(0.25) * sb * sb * e_b * s3
            + F::lit(2.25) * sb * e_b * s3 / rho
            + F::lit(6.0) * b * s4,
    }
}

impl<F: Real> InformationCoefficients<F> {
    /// S(p).
    pub fn s(&self) -> Matrix2<F> {
        self.p * self.p.transpose() * self.alpha + self.q * self.q.transpose() * self.beta
    }

    /// ∂S/∂p_k = 2α' p_k ppᵀ + α{e_k, p} + 2β' p_k qqᵀ + β{r_k, q}.
    pub fn first(&self, k: usize) -> Matrix2<F> {
        let two = F::lit(2.0);
        let (p, q) = (&self.p, &self.q);
        let (e, r) = unit_and_rotated(k);
        p * p.transpose() * (two * self.alpha1 * p[k])
            + sym_outer(&e, p) * self.alpha
            + q * q.transpose() * (two * self.beta1 * p[k])
            + sym_outer(&r, q) * self.beta
    }

    /// tr(M·∂_k∂_l S) for (k, l) = (0, 0), (0, 1), (1, 1), M symmetric, as scalars:
    /// with A = pᵀMp, B = qᵀMq, m = Mp, w = RᵀMq,
    /// `4α''p_k p_l A + 2α'δ_kl A + 4α'(p_k m_l + p_l m_k) + 2α M_kl`
    /// `+ 4β''p_k p_l B + 2β'δ_kl B + 4β'(p_k w_l + p_l w_k) + 2β (RᵀMR)_kl`.
    pub fn trace_second(&self, m: &Matrix2<F>) -> [F; 3] {
        let (two, four) = (F::lit(2.0), F::lit(4.0));
        let (p, q) = (&self.p, &self.q);
        let mp = m * p;
        let mq = m * q;
        let a = p.dot(&mp);
        let b = q.dot(&mq);
        // Rᵀv = (−v_y, v_x); RᵀMR = [[M11, −M10], [−M01, M00]].
        let w = Vector2::new(-mq.y, mq.x);
        let rmr = [m[(1, 1)], -m[(1, 0)], m[(0, 0)]];
        let mkl = [m[(0, 0)], m[(0, 1)], m[(1, 1)]];
        let pairs = [(0usize, 0usize), (0, 1), (1, 1)];
        let mut out = [F::zero(); 3];
        for (idx, &(k, l)) in pairs.iter().enumerate() {
            let delta = if k == l { two } else { F::zero() };
            let pp = p[k] * p[l];
            out[idx] = four * self.alpha2 * pp * a
                + delta * self.alpha1 * a
                + four * self.alpha1 * (p[k] * mp[l] + p[l] * mp[k])
                + two * self.alpha * mkl[idx]
                + four * self.beta2 * pp * b
                + delta * self.beta1 * b
                + four * self.beta1 * (p[k] * w[l] + p[l] * w[k])
                + two * self.beta * rmr[idx];
        }
        out
    }
}

/// e_k and r_k = R e_k, R = [[0, 1], [−1, 0]].
#[inline]
fn unit_and_rotated<F: Real>(k: usize) -> (Vector2<F>, Vector2<F>) {
    if k == 0 {
        (
            Vector2::new(F::one(), F::zero()),
            Vector2::new(F::zero(), -F::one()),
        )
    } else {
        (
            Vector2::new(F::zero(), F::one()),
            Vector2::new(F::one(), F::zero()),
        )
    }
}

/// S(p) and its derivatives as matrices.
pub fn information_derivatives<F: Real>(
    model: &SensorModel<F>,
    p: &Vector2<F>,
) -> InformationDerivatives<F> {
    let c = information_coefficients(model, p);
    let two = F::lit(2.0);
    let four = F::lit(4.0);
    let (p, q) = (&c.p, &c.q);
    let ppt = p * p.transpose();
    let qqt = q * q.transpose();
    let second = |k: usize, l: usize| {
        let delta = if k == l { F::one() } else { F::zero() };
        let (ek, rk) = unit_and_rotated::<F>(k);
        let (el, rl) = unit_and_rotated::<F>(l);
        ppt * (four * c.alpha2 * p[k] * p[l] + two * c.alpha1 * delta)
            + sym_outer(&el, p) * (two * c.alpha1 * p[k])
            + sym_outer(&ek, p) * (two * c.alpha1 * p[l])
            + sym_outer(&ek, &el) * c.alpha
            + qqt * (four * c.beta2 * p[k] * p[l] + two * c.beta1 * delta)
            + sym_outer(&rl, q) * (two * c.beta1 * p[k])
            + sym_outer(&rk, q) * (two * c.beta1 * p[l])
            + sym_outer(&rk, &rl) * c.beta
    };
    InformationDerivatives {
        s: c.s(),
        d: [c.first(0), c.first(1)],
        dd: [second(0, 0), second(0, 1), second(1, 1)],
    }
}

/// Wraps an angle to (−π, π].
#[inline]
pub fn wrap_angle<F: Real>(a: F) -> F {
    let pi = F::pi();
    let two_pi = F::two_pi();
    let mut w = a - two_pi * ((a + pi) / two_pi).floor();
    // now w ∈ [−π, π); map −π to π.
    if w <= -pi {
        w += two_pi;
    }
    if w > pi {
        w -= two_pi;
    }
    w
}

#[cfg(test)]
#[allow(clippy::float_cmp, reason = "wrap_angle maps ±π to π exactly")]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn model() -> SensorModel<f64> {
        SensorModel {
            range_peak: 15.0,
            range_shape: 0.2,
            bearing_peak: 12.0,
            bearing_shape: 0.3,
        }
    }

    #[test]
    fn information_matrix_is_ht_rinv_h() {
        let m = model();
        let p = Vector2::new(1.3_f64, -0.4);
        let (hr, hb) = jacobian(&p);
        let d = (p.norm_squared() + GEOMETRY_EPS).sqrt();
        let (a, b) = information(&m, d);
        let want = hr * hr.transpose() * a + hb * hb.transpose() * b;
        assert!((information_matrix(&m, &p) - want).amax() < 1e-14);
    }

    #[test]
    fn jacobian_matches_measurement_function() {
        // H is the derivative of h with respect to the target position.
        let robot = Vector2::new(0.3_f64, -1.2);
        let target = Vector2::new(2.0_f64, 0.7);
        let (hr, hb) = jacobian(&(robot - target));
        let h = 1e-6;
        for k in 0..2 {
            let mut tp = target;
            let mut tm = target;
            tp[k] += h;
            tm[k] -= h;
            let fd = (predict(&robot, &tp) - predict(&robot, &tm)) / (2.0 * h);
            // The 1e-4 in d and s makes H differ from the exact derivative by O(1e-4/‖p‖²).
            assert!((fd.x - hr[k]).abs() < 1e-4, "range row {k}");
            assert!((fd.y - hb[k]).abs() < 1e-4, "bearing row {k}");
        }
    }

    #[test]
    fn derivatives_match_central_differences() {
        let m = model();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..2000 {
            let p = Vector2::new(rng.random_range(-6.0..6.0), rng.random_range(-6.0..6.0));
            let dv = information_derivatives(&m, &p);
            assert!((dv.s - information_matrix(&m, &p)).amax() < 1e-12);
            let h = 1e-6;
            for k in 0..2 {
                let mut pp = p;
                let mut pm = p;
                pp[k] += h;
                pm[k] -= h;
                let fd = (information_matrix(&m, &pp) - information_matrix(&m, &pm)) / (2.0 * h);
                let scale = dv.d[k].amax().max(1e-3);
                assert!((fd - dv.d[k]).amax() / scale < 1e-6, "dS/dp{k} at {p:?}");
            }
            // Second derivatives: difference the analytic first derivatives.
            for (idx, (k, l)) in [(0usize, 0usize), (0, 1), (1, 1)].into_iter().enumerate() {
                let mut pp = p;
                let mut pm = p;
                pp[l] += h;
                pm[l] -= h;
                let fd = (information_derivatives(&m, &pp).d[k]
                    - information_derivatives(&m, &pm).d[k])
                    / (2.0 * h);
                let scale = dv.dd[idx].amax().max(1e-3);
                assert!(
                    (fd - dv.dd[idx]).amax() / scale < 1e-5,
                    "d2S/dp{k}dp{l} at {p:?}"
                );
            }
        }
    }

    #[test]
    fn scalar_second_traces_match_the_matrices() {
        let m = model();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..500 {
            let p = Vector2::new(rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
            let a: f64 = rng.random_range(0.1..2.0);
            let b: f64 = rng.random_range(0.1..2.0);
            let c = rng.random_range(-0.9..0.9) * (a * b).sqrt();
            let mm = Matrix2::new(a, c, c, b);
            let dv = information_derivatives(&m, &p);
            let t = information_coefficients(&m, &p).trace_second(&mm);
            for k in 0..3 {
                let want = (mm * dv.dd[k]).trace();
                assert!(
                    (t[k] - want).abs() <= 1e-12 * want.abs().max(1.0),
                    "{k}: {} vs {want}",
                    t[k]
                );
            }
        }
    }

    #[test]
    fn wrap_angle_lands_in_half_open_interval() {
        use core::f64::consts::PI;
        for k in -100..100 {
            let a = k as f64 * 0.37;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            let turns = (a - w) / (2.0 * PI);
            assert!((turns - turns.round()).abs() < 1e-9);
        }
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(PI), PI);
    }
}
