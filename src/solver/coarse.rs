//! Two-level preconditioner for the pressure system: particles are aggregated into coarse
//! cells (about twelve particle spacings wide), the pressure operator is summed over the cells
//! (Galerkin with piecewise-constant aggregation) and the small coarse system is solved
//! directly. The point (Jacobi) part handles short pressure waves; the coarse part the long
//! ones — the inflow-to-outflow pressure drop, the potential-flow pressure of an impulsive
//! start, a ramp of the inflow — which a Krylov method on the point part alone needs hundreds
//! of iterations to build.

use super::band_lu::BandLu;
use super::pcisph::SparseOperator;
use crate::geometry::{GridBounds, Periodicity};
use crate::particles::{Kind, Particles};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// Coarse cells and the factorised coarse operator.
#[derive(Debug, Clone, Default)]
pub struct CoarseLevel {
    nx: usize,
    ny: usize,
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
    /// Coarse cell of each particle (usize::MAX for non-fluid).
    cell_of: Vec<usize>,
    /// The fluid particles of coarse cell c, in index order: `members[member_start[c]..member_start[c + 1]]`.
    member_start: Vec<usize>,
    members: Vec<u32>,
    /// The coarse operator's rows before factorisation (scratch).
    rows: Vec<f64>,
    factors: Factors,
}

/// The coarse operator factorised: as a band where it is one (every grid with a
/// non-periodic long axis), densely with pivoting otherwise.
#[derive(Debug, Clone, Default)]
enum Factors {
    #[default]
    None,
    Band(BandLu),
    Dense(nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>),
}

impl CoarseLevel {
    /// Aggregate the fluid particles into cells of about `size`.
    pub fn aggregate(&mut self, ps: &Particles, bounds: GridBounds, per: Periodicity, size: f64) {
        let (lx, ly) = (bounds.x_max - bounds.x_min, bounds.y_max - bounds.y_min);
        let nx = ((lx / size).round() as usize).clamp(1, 64);
        let ny = ((ly / size).round() as usize).clamp(1, 64);
        self.nx = nx;
        self.ny = ny;
        self.x0 = bounds.x_min;
        self.y0 = bounds.y_min;
        self.w = lx / nx as f64;
        self.h = ly / ny as f64;
        let (x0, y0, w, h) = (self.x0, self.y0, self.w, self.h);
        self.cell_of.clear();
        self.cell_of
            .par_extend((0..ps.len()).into_par_iter().map(|i| {
                if ps.kind[i] != Kind::Fluid {
                    return usize::MAX;
                }
                let (x, y) = per.wrap(ps.x[i], ps.y[i]);
                // For c ≥ 0 the cast truncates, which is the floor (and NaN maps to 0).
                let cx = (((x - x0) / w).max(0.0) as usize).min(nx - 1);
                let cy = (((y - y0) / h).max(0.0) as usize).min(ny - 1);
                // Numbered along the longer axis: the operator is then a band of half-width
                // about twice the shorter axis's cells.
                if nx >= ny {
                    cx * ny + cy
                } else {
                    cy * nx + cx
                }
            }));
        // Counting sort of the particles by cell.
        let nc = nx * ny;
        self.member_start.clear();
        self.member_start.resize(nc + 1, 0);
        for &c in self.cell_of.iter().filter(|&&c| c != usize::MAX) {
            self.member_start[c + 1] += 1;
        }
        for c in 0..nc {
            self.member_start[c + 1] += self.member_start[c];
        }
        let mut next = self.member_start.clone();
        self.members.resize(self.member_start[nc], 0);
        for (i, &c) in self.cell_of.iter().enumerate() {
            if c != usize::MAX {
                self.members[next[c]] = i as u32;
                next[c] += 1;
            }
        }
    }

    /// Build and factorise the coarse operator from the couplings k_ij of the fine one
    /// (F_i = Σ_j k_ij (p_i − p_j)); `closed` adds a slight diagonal shift for the constant mode.
    /// Each coarse row is summed by one task over its cell's particles in index order (the
    /// result does not depend on the thread count); a pair within one cell adds to the diagonal
    /// what it takes off it, and is skipped. Done every step, so that a step depends on the
    /// state alone (bitwise replay).
    pub fn factorise(&mut self, ps: &Particles, operator: &SparseOperator, closed: bool) {
        let nc = self.nx * self.ny;
        // Row-major, kept between steps.
        let mut rows = std::mem::take(&mut self.rows);
        rows.clear();
        rows.resize(nc * nc, 0.0);
        rows.par_chunks_mut(nc.max(1))
            .enumerate()
            .for_each(|(ci, row)| {
                for &i in &self.members[self.member_start[ci]..self.member_start[ci + 1]] {
                    let (cols, vals) = operator.row(i as usize);
                    for (&j, &k) in cols.iter().zip(vals) {
                        let (j, k) = (j as usize, k as f64);
                        match ps.kind[j] {
                            Kind::Fluid => {
                                let cj = self.cell_of[j];
                                if cj != ci {
                                    row[ci] += k;
                                    row[cj] -= k;
                                }
                            }
                            // Dirichlet (p = 0) neighbours add to the diagonal only.
                            Kind::Outlet => row[ci] += k,
                            // Neumann neighbours follow the fluid: no coupling to first order.
                            Kind::Wall | Kind::Inlet => {}
                        }
                    }
                }
            });
        let scale = (0..nc)
            .map(|c| rows[c * nc + c].abs())
            .fold(0.0, f64::max)
            .max(1e-300);
        for c in 0..nc {
            let diagonal = &mut rows[c * nc + c];
            if *diagonal == 0.0 {
                // A cell without fluid (or whose fluid has no outside coupling): keep the
                // system regular.
                *diagonal = scale;
            } else if closed {
                *diagonal *= 1.0 + 1e-6;
            }
        }
        let band = BandLu::half_width(&rows, nc);
        let mut lu = match std::mem::take(&mut self.factors) {
            Factors::Band(lu) => lu,
            _ => BandLu::default(),
        };
        self.factors = if 4 * band <= nc && lu.factorise(&rows, nc, band) {
            Factors::Band(lu)
        } else {
            Factors::Dense(DMatrix::from_row_slice(nc, nc, &rows).lu())
        };
        self.rows = rows;
    }

    /// The coarse correction A_c⁻¹ Pᵀ r, one value per cell (None before the first
    /// factorisation, or if the dense fallback found the system singular); the fine one,
    /// P A_c⁻¹ Pᵀ r, is [`Self::prolongated`] of it.
    pub fn correction(&self, r: &[f64]) -> Option<Vec<f64>> {
        if matches!(self.factors, Factors::None) {
            return None;
        }
        let nc = self.nx * self.ny;
        // Restriction: each cell's sum over its members in index order (in parallel, the same
        // sums as one pass over the particles).
        let sums: Vec<f64> = (0..nc)
            .into_par_iter()
            .map(|c| {
                self.members[self.member_start[c]..self.member_start[c + 1]]
                    .iter()
                    .fold(0.0, |acc, &i| acc + r[i as usize])
            })
            .collect();
        match &self.factors {
            Factors::Band(lu) => {
                let mut x = sums;
                lu.solve(&mut x);
                Some(x)
            }
            Factors::Dense(lu) => lu
                .solve(&DVector::from_vec(sums))
                .map(|x| x.as_slice().to_vec()),
            Factors::None => None,
        }
    }

    /// Particle i's share of a coarse correction: its cell's value (0 outside the fluid, or
    /// where the value is not finite).
    #[inline(always)]
    pub fn prolongated(&self, correction: &[f64], i: usize) -> f64 {
        match self.cell_of[i] {
            usize::MAX => 0.0,
            c if correction[c].is_finite() => correction[c],
            _ => 0.0,
        }
    }
}
