//! Dense Cholesky factorisation of the leading `m × m` block of a statically sized matrix.
//!
//! The solver's Newton system has a runtime size (the free variables of this iteration) inside
//! a compile-time buffer, so nalgebra's fixed-size `Cholesky` (which factors the whole buffer)
//! does not fit; this is the textbook column-oriented algorithm on the leading block.
//! Work: m³/6 multiply-adds to factor, m² to solve. No allocation, no panics for m ≤ the
//! buffer size.

use crate::problem::DenseMatrix;
use crate::Real;

/// Factors `a[..m, ..m] = L·Lᵀ` in place (L in the lower triangle; the upper triangle is not
/// read). Returns the index of the first pivot that is not positive (or not finite) on failure.
pub fn cholesky_in_place<F: Real>(a: &mut DenseMatrix<F>, m: usize) -> Result<(), usize> {
    for j in 0..m {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if !(d > F::zero()) || !d.finite() {
            return Err(j);
        }
        let l = d.sqrt();
        a[(j, j)] = l;
        let inv = F::one() / l;
        for i in j + 1..m {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s * inv;
        }
    }
    Ok(())
}

/// Solves `L·Lᵀ x = b` in place with the factor from [`cholesky_in_place`].
pub fn cholesky_solve<F: Real>(l: &DenseMatrix<F>, m: usize, b: &mut [F]) {
    for i in 0..m {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        for k in i + 1..m {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn solves_random_spd_systems() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for m in 1..=crate::capacity::MAX_VARS_PHASE1 {
            let mut b = DenseMatrix::<f64>::zeros();
            for r in 0..m {
                for c in 0..m {
                    b[(r, c)] = rng.random_range(-1.0..1.0);
                }
            }
            // A = B Bᵀ + I on the leading block.
            let mut a = DenseMatrix::<f64>::zeros();
            for r in 0..m {
                for c in 0..m {
                    let mut s = if r == c { 1.0 } else { 0.0 };
                    for k in 0..m {
                        s += b[(r, k)] * b[(c, k)];
                    }
                    a[(r, c)] = s;
                }
            }
            let x: [f64; 40] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let mut rhs = [0.0; 40];
            for r in 0..m {
                rhs[r] = (0..m).map(|c| a[(r, c)] * x[c]).sum();
            }
            let mut l = a;
            cholesky_in_place(&mut l, m).unwrap();
            cholesky_solve(&l, m, &mut rhs);
            for r in 0..m {
                assert!((rhs[r] - x[r]).abs() < 1e-9, "m={m} r={r}");
            }
        }
    }

    #[test]
    fn reports_the_failing_pivot() {
        let mut a = DenseMatrix::<f64>::zeros();
        a[(0, 0)] = 1.0;
        a[(1, 1)] = -1.0;
        a[(2, 2)] = 1.0;
        assert_eq!(cholesky_in_place(&mut a, 3), Err(1));
    }
}
