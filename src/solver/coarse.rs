//! Two-level preconditioner for the pressure system: particles are aggregated into coarse
//! cells (about twelve of the finest spacings wide, at most about a thousand cells), the
//! pressure operator is summed over the cells (Galerkin with piecewise-constant aggregation)
//! and the small coarse system is solved directly. The point (Jacobi) part handles short
//! pressure waves; the coarse part the long ones — the inflow-to-outflow pressure drop, the
//! potential-flow pressure of an impulsive start, a ramp of the inflow — which a Krylov method
//! on the point part alone needs hundreds of iterations to build.

use super::band_lu::BandLu;
use super::pcisph::SparseOperator;
use crate::geometry::{GridBounds, Periodicity};
use crate::particles::{Kind, Particles};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// At most this many coarse cells along an axis.
const MAX_CELLS_PER_AXIS: usize = 128;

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
    /// A bound on the coarse operator's half-width from the cells' geometry (`aggregate`):
    /// `Some` where the operator is assembled straight into band storage, `None` where the
    /// long axis is periodic (its wrap couples the first cells to the last) or the band would
    /// be most of the matrix, and the operator is assembled densely.
    band: Option<usize>,
    /// The coarse operator's dense rows before factorisation (scratch of the dense path).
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
    /// Aggregate the fluid particles into cells of about `size`; `reach` is the longest pair
    /// distance (the widest kernel support), which bounds how many cells apart two coupled
    /// particles can sit.
    pub fn aggregate(
        &mut self,
        ps: &Particles,
        bounds: GridBounds,
        per: Periodicity,
        size: f64,
        reach: f64,
    ) {
        let (lx, ly) = (bounds.x_max - bounds.x_min, bounds.y_max - bounds.y_min);
        let nx = ((lx / size).round() as usize).clamp(1, MAX_CELLS_PER_AXIS);
        let ny = ((ly / size).round() as usize).clamp(1, MAX_CELLS_PER_AXIS);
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
        // Cells are numbered along the longer axis, `across` to a column: a particle couples
        // only to particles within `reach`, at most `steps_along` columns and `steps_across`
        // cells of a column away (or, on a periodic short axis, across its wrap, which stays
        // within the same columns), so within a band of this half-width.
        let (along, across, cell_along, cell_across, period_along, period_across) = if nx >= ny {
            (nx, ny, self.w, self.h, per.period_x, per.period_y)
        } else {
            (ny, nx, self.h, self.w, per.period_y, per.period_x)
        };
        let steps_along = (reach / cell_along).ceil() as usize;
        let steps_across = if period_across > 0.0 {
            across - 1
        } else {
            ((reach / cell_across).ceil() as usize).min(across - 1)
        };
        let half_width = steps_along * across + steps_across;
        self.band = (period_along == 0.0 && 4 * half_width <= along * across).then_some(half_width);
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
        let mut lu = match std::mem::take(&mut self.factors) {
            Factors::Band(lu) => lu,
            _ => BandLu::default(),
        };
        if let Some(b) = self.band {
            if self.assemble_band(ps, operator, closed, &mut lu, b) && lu.factorise_in_place() {
                self.factors = Factors::Band(lu);
                return;
            }
        }
        // Dense: a periodic long axis, or a band the geometry's bound did not hold or whose
        // elimination without pivoting met a zero pivot.
        let nc = self.nx * self.ny;
        let mut rows = std::mem::take(&mut self.rows);
        rows.clear();
        rows.resize(nc * nc, 0.0);
        rows.par_chunks_mut(nc.max(1))
            .enumerate()
            .for_each(|(ci, row)| {
                self.couplings(ps, operator, ci, |cj, k| row[cj] += k);
            });
        regularise(&mut rows, nc, nc + 1, 0, closed);
        let band = BandLu::half_width(&rows, nc);
        self.factors = if 4 * band <= nc && lu.factorise(&rows, nc, band) {
            Factors::Band(lu)
        } else {
            Factors::Dense(DMatrix::from_row_slice(nc, nc, &rows).lu())
        };
        self.rows = rows;
    }

    /// The coarse operator straight into `lu`'s band storage of half-width `b`, without the
    /// dense n × n matrix (8 MB a step at a thousand cells). False if a coupling fell outside
    /// the band.
    fn assemble_band(
        &self,
        ps: &Particles,
        operator: &SparseOperator,
        closed: bool,
        lu: &mut BandLu,
        b: usize,
    ) -> bool {
        let nc = self.nx * self.ny;
        let w = 2 * b + 1;
        let band = lu.storage(nc, b);
        let inside = band
            .par_chunks_mut(w)
            .enumerate()
            .map(|(ci, row)| {
                let mut inside = true;
                self.couplings(ps, operator, ci, |cj, k| match (cj + b).checked_sub(ci) {
                    Some(at) if at < w => row[at] += k,
                    _ => inside = false,
                });
                inside
            })
            .reduce(|| true, |a, b| a && b);
        regularise(band, nc, w, b, closed);
        inside
    }

    /// Coarse row `ci` of the Galerkin operator, `add(cj, k)` for each of its terms in a fixed
    /// order (its cell's particles in index order, each one's operator row in order): the sums
    /// do not depend on the thread count. A pair within one cell adds to the diagonal what it
    /// takes off it, and is skipped.
    #[inline(always)]
    fn couplings(
        &self,
        ps: &Particles,
        operator: &SparseOperator,
        ci: usize,
        mut add: impl FnMut(usize, f64),
    ) {
        for &i in &self.members[self.member_start[ci]..self.member_start[ci + 1]] {
            let (cols, vals) = operator.row(i as usize);
            for (&j, &k) in cols.iter().zip(vals) {
                let (j, k) = (j as usize, k as f64);
                match ps.kind[j] {
                    Kind::Fluid => {
                        let cj = self.cell_of[j];
                        if cj != ci {
                            add(ci, k);
                            add(cj, -k);
                        }
                    }
                    // Dirichlet (p = 0) neighbours add to the diagonal only.
                    Kind::Outlet => add(ci, k),
                    // Neumann neighbours follow the fluid: no coupling to first order.
                    Kind::Wall | Kind::Inlet => {}
                }
            }
        }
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

/// Keep the coarse system regular (cell c's diagonal at `values[c * stride + offset]`): a cell
/// without fluid (or whose fluid has no outside coupling) gets the largest diagonal; in a
/// closed box a slight diagonal shift takes the constant mode out of the null space.
fn regularise(values: &mut [f64], nc: usize, stride: usize, offset: usize, closed: bool) {
    let scale = (0..nc)
        .map(|c| values[c * stride + offset].abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    for c in 0..nc {
        let d = &mut values[c * stride + offset];
        if *d == 0.0 {
            *d = scale;
        } else if closed {
            *d *= 1.0 + 1e-6;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;
    use crate::solver::Simulation;

    /// The coarse operator assembled straight into band storage is bitwise the one assembled
    /// densely (the same sums in the same order, the band's extra zeros never filled), and a
    /// band too narrow for the couplings falls back to the dense assembly.
    #[test]
    fn the_band_assembly_is_the_dense_one() {
        let set = ["particles.spacing=0.2", "output.vtk_interval=0.0"].map(String::from);
        let scene = Scene::load("seed").unwrap().with_overrides(&set).unwrap();
        let mut sim = Simulation::new(&scene).unwrap();
        sim.step().unwrap();
        let (ps, ws) = (&sim.particles, &sim.workspace);
        let r: Vec<f64> = (0..ps.len())
            .map(|i| ((i * 7919) % 1000) as f64 * 1e-3 - 0.5)
            .collect();
        let corrected = |band: Option<usize>| {
            let mut level = ws.coarse.clone();
            level.band = band;
            level.factorise(ps, &ws.operator, false);
            (level.correction(&r).unwrap(), level.factors)
        };
        let bound = ws.coarse.band.expect("an open domain's operator is a band");
        let (by_band, factors) = corrected(Some(bound));
        assert!(matches!(factors, Factors::Band(ref lu) if lu.half_width_used() == bound));
        let (dense, _) = corrected(None);
        let (narrow, _) = corrected(Some(1));
        assert!(by_band.iter().all(|v| v.is_finite()) && by_band.iter().any(|v| *v != 0.0));
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&by_band), bits(&dense));
        assert_eq!(bits(&narrow), bits(&dense));
    }
}
