//! Interacting pairs at the step's start: for every particle i, each neighbour j within the
//! pair's kernel support 2h_ij, with r_ij = x_i − x_j, W_ij and (1/r) dW/dr. Computed once per
//! step, by the neighbour search as it scans; the K density iterations, the wall boundary and
//! the viscosity all reuse it, so the inner loops are sums of products without square roots or
//! periodic wrapping.

use crate::kernel::WendlandC2;

/// One interacting pair (i, j) seen from i, in 20 bytes (48 in f64 with the operator's
/// coefficient): the step streams through the table a dozen times, and at 120,000 particles it
/// is the largest array. Single precision keeps 7 digits of r_ij, W and ∇W, far below the
/// discretisation error of the sums they enter (which are accumulated in f64).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Pair {
    pub j: u32,
    dx: f32,
    dy: f32,
    w: f32,
    g: f32,
}

impl Pair {
    /// The pair (i, j) at separation r_ij = (dx, dy), r² = dx² + dy² < 4 h_ij², with its
    /// kernel values.
    #[inline(always)]
    pub(super) fn new(j: u32, dx: f64, dy: f64, r2: f64, hij: f64) -> Pair {
        let (w, g) = WendlandC2::w_and_grad_over_r(r2.sqrt(), hij);
        Pair {
            j,
            dx: dx as f32,
            dy: dy as f32,
            w: w as f32,
            g: g as f32,
        }
    }

    /// x_i − x_j (minimum image).
    #[inline(always)]
    pub fn dx(&self) -> f64 {
        self.dx as f64
    }

    /// y_i − y_j (minimum image).
    #[inline(always)]
    pub fn dy(&self) -> f64 {
        self.dy as f64
    }

    /// W(r_ij, h_ij).
    #[inline(always)]
    pub fn w(&self) -> f64 {
        self.w as f64
    }

    /// (1/r) dW/dr: ∇_i W_ij = g r_ij.
    #[inline(always)]
    pub fn g(&self) -> f64 {
        self.g as f64
    }
}

/// Particles per chunk of the table: the neighbour search fills one chunk per task.
pub(crate) const ROWS_PER_CHUNK: usize = 256;

/// The pairs of every particle, row after row without gaps, in chunks of [`ROWS_PER_CHUNK`]
/// consecutive particles: the loops over pairs stream through memory, and a strided layout's
/// unused tails — up to half the table where particle sizes mix and one row is much longer
/// than the mean — cost no memory traffic. The neighbour search writes each chunk as it scans
/// (`NeighbourSearch::build`): no lists are kept beside it, and no second pass lays it out.
#[derive(Debug, Clone, Default)]
pub struct PairTable {
    chunks: Vec<Vec<Pair>>,
    /// Row i is `chunks[i / ROWS_PER_CHUNK][rows[i][0]..rows[i][1]]`.
    rows: Vec<[u32; 2]>,
    len: usize,
}

impl PairTable {
    /// Sized for n particles, for the search to fill: the chunks (emptied) and the row bounds.
    pub(super) fn chunks_for(&mut self, n: usize) -> (&mut [Vec<Pair>], &mut [[u32; 2]]) {
        self.chunks
            .resize_with(n.div_ceil(ROWS_PER_CHUNK), Vec::new);
        self.chunks.truncate(n.div_ceil(ROWS_PER_CHUNK));
        self.rows.clear();
        self.rows.resize(n, [0; 2]);
        (&mut self.chunks, &mut self.rows)
    }

    /// After the search filled the chunks.
    pub(super) fn filled(&mut self) {
        self.len = self.chunks.iter().map(Vec::len).sum();
    }

    /// The pairs of particle i (i itself included, with r = 0).
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[Pair] {
        let [s, e] = self.rows[i];
        &self.chunks[i / ROWS_PER_CHUNK][s as usize..e as usize]
    }

    /// Summation density of particle i, Σ_j m_j W_ij over its row (i itself included).
    #[inline]
    pub fn summation_density(&self, i: usize, mass: &[f64]) -> f64 {
        self.of(i).iter().map(|q| mass[q.j as usize] * q.w()).sum()
    }

    /// Number of interacting pairs (self pairs included).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
