//! LU factorisation of a banded matrix without pivoting, for the coarse pressure system.
//!
//! The coarse cells tile a grid (a quadtree over it where the particles' size doubles), and
//! ordered along its longer axis their operator couples each cell only to cells within about
//! two columns: a band of half-width ~2 n_y on a uniform grid (a periodic short axis wraps
//! within that band). Factorised as a band, `seed`'s 208 cells cost n b² ≈ 5·10⁴ operations
//! instead of the dense n³/3 ≈ 3·10⁶ (0.7 ms a step, serial). The
//! operator is a diagonally dominant M-matrix (a Galerkin sum of the compact SPH Laplacian), for
//! which elimination without pivoting is stable; a zero or non-finite pivot is reported and the
//! caller falls back to the dense LU with pivoting.

/// L and U of a band matrix in one array, row r holding columns r − b ..= r + b.
#[derive(Debug, Clone, Default)]
pub struct BandLu {
    n: usize,
    /// Half-width: a_rc = 0 for |r − c| > b.
    b: usize,
    /// Row r, column c at `r * (2b + 1) + (c + b − r)`.
    a: Vec<f64>,
}

impl BandLu {
    /// The half-width of the dense row-major n × n matrix `dense` (0 for a diagonal one).
    pub fn half_width(dense: &[f64], n: usize) -> usize {
        let mut b = 0;
        for r in 0..n {
            let row = &dense[r * n..(r + 1) * n];
            if let Some(first) = row.iter().position(|&v| v != 0.0) {
                b = b.max(r.saturating_sub(first));
            }
            if let Some(last) = row.iter().rposition(|&v| v != 0.0) {
                b = b.max(last.saturating_sub(r));
            }
        }
        b
    }

    /// Factorise the dense row-major n × n matrix `dense`, whose entries beyond half-width `b`
    /// are zero, reusing this one's memory. False if a pivot is zero or not finite.
    pub fn factorise(&mut self, dense: &[f64], n: usize, b: usize) -> bool {
        let w = 2 * b + 1;
        let band = self.storage(n, b);
        for r in 0..n {
            for c in r.saturating_sub(b)..(r + b + 1).min(n) {
                band[r * w + c + b - r] = dense[r * n + c];
            }
        }
        self.factorise_in_place()
    }

    /// Zeroed band storage of an n × n matrix of half-width b, to be filled and then
    /// factorised by [`Self::factorise_in_place`]: row r's column c at `r * (2b + 1) + c + b − r`.
    pub fn storage(&mut self, n: usize, b: usize) -> &mut [f64] {
        self.n = n;
        self.b = b;
        self.a.clear();
        self.a.resize(n * (2 * b + 1), 0.0);
        &mut self.a
    }

    /// Factorise the matrix in [`Self::storage`] in place. False if a pivot is zero or not
    /// finite.
    pub fn factorise_in_place(&mut self) -> bool {
        let (n, b) = (self.n, self.b);
        let w = 2 * b + 1;
        let a = &mut self.a;
        for k in 0..n {
            let pivot = a[k * w + b];
            if pivot == 0.0 || !pivot.is_finite() {
                return false;
            }
            let end = (k + b + 1).min(n);
            for i in k + 1..end {
                // Row i's column c sits at i·w + c + b − i.
                let l = a[i * w + k + b - i] / pivot;
                a[i * w + k + b - i] = l;
                if l != 0.0 {
                    for c in k + 1..end {
                        a[i * w + c + b - i] -= l * a[k * w + c + b - k];
                    }
                }
            }
        }
        true
    }

    /// The half-width of the factorised matrix.
    #[cfg(test)]
    pub fn half_width_used(&self) -> usize {
        self.b
    }

    /// Solve A x = rhs in place.
    pub fn solve(&self, x: &mut [f64]) {
        let (n, b, w, a) = (self.n, self.b, 2 * self.b + 1, &self.a);
        // L y = rhs (unit diagonal), then U x = y.
        for r in 0..n {
            let mut s = x[r];
            for c in r.saturating_sub(b)..r {
                s -= a[r * w + c + b - r] * x[c];
            }
            x[r] = s;
        }
        for r in (0..n).rev() {
            let mut s = x[r];
            for c in r + 1..(r + b + 1).min(n) {
                s -= a[r * w + c + b - r] * x[c];
            }
            x[r] = s / a[r * w + b];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A diagonally dominant band matrix (half-width b, with a wrap-around coupling inside the
    /// band as a periodic axis gives): the band LU solves it as the dense LU with pivoting does.
    #[test]
    fn solves_as_the_dense_lu() {
        let (n, b) = (60, 7);
        let mut seed = 12345u64;
        let mut rnd = || crate::test_random::uniform(&mut seed);
        let mut dense = vec![0.0; n * n];
        for r in 0..n {
            let mut off = 0.0;
            for c in r.saturating_sub(b)..(r + b + 1).min(n) {
                if c != r && rnd() < 0.5 {
                    let v = -rnd();
                    dense[r * n + c] = v;
                    off += v.abs();
                }
            }
            dense[r * n + r] = off + 0.1 * rnd();
        }
        assert!(BandLu::half_width(&dense, n) <= b);
        let rhs: Vec<f64> = (0..n).map(|_| rnd() - 0.5).collect();
        let mut lu = BandLu::default();
        assert!(lu.factorise(&dense, n, BandLu::half_width(&dense, n)));
        let mut x = rhs.clone();
        lu.solve(&mut x);
        let m = nalgebra::DMatrix::from_row_slice(n, n, &dense);
        let want = m
            .clone()
            .lu()
            .solve(&nalgebra::DVector::from_vec(rhs.clone()))
            .unwrap();
        for r in 0..n {
            assert!((x[r] - want[r]).abs() < 1e-10 * want.amax(), "row {r}");
        }
        // And A x = rhs itself.
        let ax = m * nalgebra::DVector::from_vec(x);
        for r in 0..n {
            assert!((ax[r] - rhs[r]).abs() < 1e-12, "row {r}");
        }
    }

    #[test]
    fn reports_a_zero_pivot() {
        let dense = [0.0, 1.0, 1.0, 0.0];
        let mut lu = BandLu::default();
        assert!(!lu.factorise(&dense, 2, 1));
    }

    #[test]
    fn half_width_of_a_diagonal_and_a_full_matrix() {
        assert_eq!(BandLu::half_width(&[1.0, 0.0, 0.0, 2.0], 2), 0);
        assert_eq!(BandLu::half_width(&[1.0; 9], 3), 2);
    }
}
