//! The solver's dense symmetric matrices, stored packed, and their Cholesky factorisation.
//!
//! The Newton matrix is symmetric and its size is a runtime value (the free variables of this
//! iteration) inside a compile-time capacity of `MAX_VARS_PHASE1 = 33`. Storing only the lower
//! triangle, row by row (`(r, c)`, r ≥ c, at `r(r+1)/2 + c`), halves the memory of the solver's
//! two matrices: 561 instead of 1 089 scalars each (4.2 KiB saved in f32 on the MCU). nalgebra's
//! fixed-size `Cholesky` factors the whole buffer, so the factorisation is the textbook
//! column-oriented algorithm on the leading `m × m` block. Work: m³/6 multiply-adds to factor,
//! m² to solve. No allocation, no panics for indices below the capacity.

use crate::capacity::MAX_VARS_PHASE1;
use crate::Real;

/// Number of stored entries of a packed `MAX_VARS_PHASE1²` symmetric matrix.
pub const PACKED_LEN: usize = MAX_VARS_PHASE1 * (MAX_VARS_PHASE1 + 1) / 2;

/// A symmetric matrix of capacity `MAX_VARS_PHASE1²`, lower triangle packed by rows.
#[derive(Clone, Debug)]
pub struct SymMatrix<F> {
    data: [F; PACKED_LEN],
}

#[inline(always)]
fn index(r: usize, c: usize) -> usize {
    let (r, c) = if r >= c { (r, c) } else { (c, r) };
    r * (r + 1) / 2 + c
}

impl<F: Real> Default for SymMatrix<F> {
    fn default() -> Self {
        Self::zeros()
    }
}

impl<F: Real> SymMatrix<F> {
    /// The zero matrix.
    pub fn zeros() -> Self {
        Self {
            data: [F::zero(); PACKED_LEN],
        }
    }

    /// Zeroes the leading `n × n` block.
    pub fn clear(&mut self, n: usize) {
        self.data[..n * (n + 1) / 2].fill(F::zero());
    }

    /// Copies the leading `n × n` block of `other` (the packed entries, one copy).
    pub fn copy_leading(&mut self, other: &Self, n: usize) {
        let len = n * (n + 1) / 2;
        self.data[..len].copy_from_slice(&other.data[..len]);
    }

    /// Entry (r, c) = entry (c, r).
    #[inline(always)]
    pub fn get(&self, r: usize, c: usize) -> F {
        self.data[index(r, c)]
    }

    /// Sets entry (r, c), and so (c, r).
    #[inline(always)]
    pub fn set(&mut self, r: usize, c: usize, v: F) {
        self.data[index(r, c)] = v;
    }

    /// Adds `v` to entry (r, c), r ≥ c (the stored one): [`SymMatrix::add`] without the swap.
    #[inline(always)]
    pub fn add_lower(&mut self, r: usize, c: usize, v: F) {
        debug_assert!(r >= c);
        self.data[r * (r + 1) / 2 + c] += v;
    }

    /// Adds `v` to entry (r, c), and so to (c, r): add each symmetric pair once.
    #[inline(always)]
    pub fn add(&mut self, r: usize, c: usize, v: F) {
        self.data[index(r, c)] += v;
    }
}

/// Factors the leading `m × m` block, `A = L·Lᵀ`, in place (L in the packed lower triangle).
/// Returns the index of the first pivot that is not positive (or not finite) on failure.
///
/// Row r of the packed triangle is the contiguous run `data[r(r+1)/2 ..][..=r]`, so every inner
/// product below is over two contiguous slices (same order of operations as the textbook
/// loops, without recomputing a packed index per entry).
pub fn cholesky_in_place<F: Real>(a: &mut SymMatrix<F>, m: usize) -> Result<(), usize> {
    let m = m.min(MAX_VARS_PHASE1);
    let data = &mut a.data;
    for j in 0..m {
        let rj = j * (j + 1) / 2;
        let (head, tail) = data.split_at_mut(rj + j);
        let row_j = &head[rj..];
        let mut d = tail[0];
        for &l in row_j {
            d -= l * l;
        }
        if !(d > F::zero()) || !d.finite() {
            return Err(j);
        }
        let l = d.root();
        tail[0] = l;
        let inv = F::one() / l;
        // Rows below j: row i starts at i(i+1)/2 (i > j, so past row j's end).
        let mut ri = rj + j + 1;
        for i in j + 1..m {
            let row_i = &mut tail[ri - rj - j..][..=j];
            let (lead, rest) = row_i.split_at_mut(j);
            let mut s = rest[0];
            for (x, y) in lead.iter().zip(row_j) {
                s -= *x * *y;
            }
            rest[0] = s * inv;
            ri += i + 1;
        }
    }
    Ok(())
}

/// Solves `L·Lᵀ x = b` in place with the factor from [`cholesky_in_place`].
pub fn cholesky_solve<F: Real>(l: &SymMatrix<F>, m: usize, b: &mut [F]) {
    let m = m.min(MAX_VARS_PHASE1).min(b.len());
    let data = &l.data;
    let mut ri = 0;
    for i in 0..m {
        let row = &data[ri..ri + i + 1];
        let mut s = b[i];
        for (x, y) in row[..i].iter().zip(&b[..i]) {
            s -= *x * *y;
        }
        b[i] = s / row[i];
        ri += i + 1;
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        // Column i below the diagonal: (k, i) for k > i, at k(k+1)/2 + i.
        let mut rk = (i + 1) * (i + 2) / 2;
        for k in i + 1..m {
            s -= data[rk + i] * b[k];
            rk += k + 1;
        }
        b[i] = s / data[i * (i + 1) / 2 + i];
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp, reason = "stored entries read back exactly")]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn packed_storage_is_symmetric() {
        let mut a = SymMatrix::<f64>::zeros();
        a.set(3, 1, 2.0);
        a.add(1, 3, 0.5);
        assert_eq!(a.get(1, 3), 2.5);
        assert_eq!(a.get(3, 1), 2.5);
        a.set(MAX_VARS_PHASE1 - 1, MAX_VARS_PHASE1 - 1, 7.0);
        assert_eq!(a.get(MAX_VARS_PHASE1 - 1, MAX_VARS_PHASE1 - 1), 7.0);
        a.clear(4);
        assert_eq!(a.get(3, 1), 0.0);
        assert_eq!(a.get(MAX_VARS_PHASE1 - 1, MAX_VARS_PHASE1 - 1), 7.0);
    }

    #[test]
    fn solves_random_spd_systems() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for m in 1..=MAX_VARS_PHASE1 {
            let b: [[f64; MAX_VARS_PHASE1]; MAX_VARS_PHASE1] =
                core::array::from_fn(|_| core::array::from_fn(|_| rng.random_range(-1.0..1.0)));
            // A = B Bᵀ + I on the leading block.
            let mut a = SymMatrix::<f64>::zeros();
            let mut dense = [[0.0; MAX_VARS_PHASE1]; MAX_VARS_PHASE1];
            for r in 0..m {
                for c in 0..=r {
                    let mut s = if r == c { 1.0 } else { 0.0 };
                    for k in 0..m {
                        s += b[r][k] * b[c][k];
                    }
                    a.set(r, c, s);
                    dense[r][c] = s;
                    dense[c][r] = s;
                }
            }
            let x: [f64; MAX_VARS_PHASE1] = core::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let mut rhs = [0.0; MAX_VARS_PHASE1];
            for r in 0..m {
                rhs[r] = (0..m).map(|c| dense[r][c] * x[c]).sum();
            }
            cholesky_in_place(&mut a, m).unwrap();
            cholesky_solve(&a, m, &mut rhs);
            for r in 0..m {
                assert!((rhs[r] - x[r]).abs() < 1e-9, "m={m} r={r}");
            }
        }
    }

    #[test]
    fn reports_the_failing_pivot() {
        let mut a = SymMatrix::<f64>::zeros();
        a.set(0, 0, 1.0);
        a.set(1, 1, -1.0);
        a.set(2, 2, 1.0);
        assert_eq!(cholesky_in_place(&mut a, 3), Err(1));
    }
}
