//! Interacting pairs at the step's start: for every particle i, each neighbour j within the
//! pair's kernel support 2h_ij, with r_ij = x_i − x_j, W_ij and (1/r) dW/dr. Computed once per
//! step; the K density iterations, the wall boundary and the viscosity all reuse it, so the
//! inner loops are sums of products without square roots or periodic wrapping.

use super::NeighbourList;
use crate::kernel::{pair_h, WendlandC2};
use rayon::prelude::*;

/// One interacting pair (i, j) seen from i.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Pair {
    pub j: u32,
    /// r_ij = x_i − x_j (minimum image).
    pub dx: f64,
    pub dy: f64,
    /// W(r_ij, h_ij).
    pub w: f64,
    /// (1/r) dW/dr: ∇_i W_ij = g r_ij.
    pub g: f64,
    /// Coefficient of the pair in the step's pressure operator (set by the solver).
    pub k: f64,
}

#[derive(Debug, Clone, Default)]
pub struct PairTable {
    stride: usize,
    count: Vec<u32>,
    pairs: Vec<Pair>,
}

impl PairTable {
    /// Fill from the neighbour lists at positions (x, y) with smoothing lengths h.
    pub fn build(&mut self, list: &NeighbourList, x: &[f64], y: &[f64], h: &[f64]) {
        let n = x.len();
        let per = list.periodicity();
        self.stride = (0..n).map(|i| list.of(i).len()).max().unwrap_or(0).max(1);
        self.count.resize(n, 0);
        self.pairs.resize(n * self.stride, Pair::default());
        let stride = self.stride;
        self.pairs
            .par_chunks_mut(stride)
            .zip(self.count.par_iter_mut())
            .enumerate()
            .for_each(|(i, (slots, c))| {
                let (xi, yi, hi) = (x[i], y[i], h[i]);
                let mut k = 0;
                for &j in list.of(i) {
                    let ju = j as usize;
                    let (dx, dy) = per.delta(xi, yi, x[ju], y[ju]);
                    let hij = pair_h(hi, h[ju]);
                    let r2 = dx * dx + dy * dy;
                    if r2 < 4.0 * hij * hij {
                        let (w, g) = WendlandC2::w_and_grad_over_r(r2.sqrt(), hij);
                        slots[k] = Pair {
                            j,
                            dx,
                            dy,
                            w,
                            g,
                            k: 0.0,
                        };
                        k += 1;
                    }
                }
                *c = k as u32;
            });
    }

    /// The pairs of particle i (i itself included, with r = 0).
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[Pair] {
        let s = i * self.stride;
        &self.pairs[s..s + self.count[i] as usize]
    }

    /// Visit every particle's pairs mutably, in parallel.
    pub fn for_each_row_mut(&mut self, f: impl Fn(usize, &mut [Pair]) + Sync) {
        let stride = self.stride;
        self.pairs
            .par_chunks_mut(stride)
            .zip(self.count.par_iter())
            .enumerate()
            .for_each(|(i, (row, &c))| f(i, &mut row[..c as usize]));
    }

    /// Number of interacting pairs (self pairs included).
    pub fn len(&self) -> usize {
        self.count.iter().map(|&c| c as usize).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
