//! Two-level preconditioner for the pressure system: particles are aggregated into coarse
//! cells (about twelve of their own spacings wide, at most about a thousand cells), the
//! pressure operator is summed over the cells (Galerkin with piecewise-constant aggregation)
//! and the small coarse system is solved directly. The point (Jacobi) part handles short
//! pressure waves; the coarse part the long ones — the inflow-to-outflow pressure drop, the
//! potential-flow pressure of an impulsive start, a ramp of the inflow — which a Krylov method
//! on the point part alone needs hundreds of iterations to build.
//!
//! Where the particles' size varies (nested buffers), the cells follow it: a quadtree over a
//! base grid of cells twelve of the finest spacings wide joins 2 × 2, 4 × 4 or 8 × 8 of them
//! where every particle inside is at least 2, 4 or 8 times the finest. A uniform grid capped at
//! a thousand cells made them 35 of the finest spacings wide in a 50 × 32 D domain at 28
//! particles per diameter, and GMRES(10) then kept 0.64 of the residual a step until the run
//! failed (docs/validation.md, "The coarse cells").

use super::band_lu::BandLu;
use super::pcisph::SparseOperator;
use crate::geometry::{GridBounds, Periodicity};
use crate::particles::{Kind, Particles};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// A cell is about this many of its particles' spacings wide.
const SPACINGS_PER_CELL: f64 = 12.0;

/// The cell count at most (about): the band LU is serial and costs n b². On one grid of
/// 1,040 cells of one size (b ≈ 2 √n) it took 2.9 % of the instructions of a step of
/// `re100-unconfined`; twelve spacings of their own particles make 428 cells there, 208 in `seed`
/// and `seed-single` and 200 in `re100-compact`.
const COARSE_CELLS: usize = 1024;

/// At most this many base cells along an axis.
const MAX_CELLS_PER_AXIS: usize = 128;

/// A cell joins at most 2^MAX_DEPTH × 2^MAX_DEPTH base cells.
const MAX_DEPTH: u8 = 3;

/// Coarse cells and the factorised coarse operator.
#[derive(Debug, Clone, Default)]
pub struct CoarseLevel {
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
    /// Scratch of `aggregate`, kept so that a step allocates nothing.
    grid: BaseGrid,
}

/// The base grid under the cells, numbered along its longer axis (`along`), `across` to a
/// column: base cell (a, c) is `a * across + c`.
#[derive(Debug, Clone, Default)]
struct BaseGrid {
    /// Whether x is the longer axis.
    x_along: bool,
    along: usize,
    across: usize,
    /// Each fluid particle's depth: how many doublings of the finest spacing it is.
    particle_depth: Vec<u8>,
    /// Each fluid particle's base cell (usize::MAX for non-fluid).
    base_of: Vec<usize>,
    /// How many times (as a power of 2) a cell may be wider than a base cell at each base
    /// cell: the least of its fluid particles' depths (u8::MAX where it holds none).
    depth: Vec<u8>,
    /// The cells as blocks of base cells, `[a0, c0, side]`, sorted by (a0, c0).
    blocks: Vec<[usize; 3]>,
    /// The cell of each base cell.
    cell_of_base: Vec<usize>,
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
    /// The number of cells.
    fn cells(&self) -> usize {
        self.grid.blocks.len()
    }

    /// Aggregate the fluid particles into cells about twelve of their own spacings wide
    /// (`spacing` is the finest particles'), coarser everywhere if that would make more than
    /// about [`COARSE_CELLS`]; `reach` is the longest pair distance (the widest kernel
    /// support), which bounds how many cells apart two coupled particles can sit.
    pub fn aggregate(
        &mut self,
        ps: &Particles,
        bounds: GridBounds,
        per: Periodicity,
        spacing: f64,
        reach: f64,
    ) {
        let (lx, ly) = (bounds.x_max - bounds.x_min, bounds.y_max - bounds.y_min);
        let grid = &mut self.grid;
        // How many doublings of the finest spacing each fluid particle has: the depth of the
        // quadtree's cells it may sit in (√2 counts none, so `seed`'s cells are its base grid).
        grid.particle_depth.clear();
        grid.particle_depth
            .par_extend(ps.kind.par_iter().zip(&ps.diameter).map(|(&k, &d)| {
                if k == Kind::Fluid {
                    particle_depth(d, spacing)
                } else {
                    0
                }
            }));
        let deepest = grid.particle_depth.iter().copied().fold(0, u8::max);
        let mut size = SPACINGS_PER_CELL * spacing;
        for attempt in 0.. {
            let nx = ((lx / size).round() as usize).clamp(1, MAX_CELLS_PER_AXIS);
            let ny = ((ly / size).round() as usize).clamp(1, MAX_CELLS_PER_AXIS);
            let (w, h) = (lx / nx as f64, ly / ny as f64);
            let x_along = nx >= ny;
            grid.x_along = x_along;
            (grid.along, grid.across) = if x_along { (nx, ny) } else { (ny, nx) };
            let across = grid.across;
            grid.base_of.clear();
            grid.base_of
                .par_extend((0..ps.len()).into_par_iter().map(|i| {
                    if ps.kind[i] != Kind::Fluid {
                        return usize::MAX;
                    }
                    let (x, y) = per.wrap(ps.x[i], ps.y[i]);
                    // For c ≥ 0 the cast truncates, which is the floor (and NaN maps to 0).
                    let cx = (((x - bounds.x_min) / w).max(0.0) as usize).min(nx - 1);
                    let cy = (((y - bounds.y_min) / h).max(0.0) as usize).min(ny - 1);
                    if x_along {
                        cx * across + cy
                    } else {
                        cy * across + cx
                    }
                }));
            grid.depth.clear();
            grid.depth.resize(nx * ny, u8::MAX);
            for (&b, &d) in grid.base_of.iter().zip(&grid.particle_depth) {
                if b != usize::MAX {
                    grid.depth[b] = grid.depth[b].min(d);
                }
            }
            grid.blocks.clear();
            let top = 1 << deepest;
            for a in (0..grid.along).step_by(top) {
                for c in (0..across).step_by(top) {
                    grid.split_into_blocks(a, c, top, deepest);
                }
            }
            let cells = grid.blocks.len();
            // Past the cap: base cells wider by the excess (the count goes as 1 / size²).
            if cells <= COARSE_CELLS || attempt == 8 || (nx == 1 && ny == 1) {
                break;
            }
            size *= (cells as f64 / COARSE_CELLS as f64).sqrt() * 1.01;
        }
        grid.blocks.sort_unstable();
        let (along, across) = (grid.along, grid.across);
        grid.cell_of_base.clear();
        grid.cell_of_base.resize(along * across, usize::MAX);
        for (cell, &[a0, c0, side]) in grid.blocks.iter().enumerate() {
            for a in a0..(a0 + side).min(along) {
                for c in c0..(c0 + side).min(across) {
                    grid.cell_of_base[a * across + c] = cell;
                }
            }
        }
        let nc = grid.blocks.len();
        self.cell_of.clear();
        self.cell_of.par_extend(grid.base_of.par_iter().map(|&b| {
            if b == usize::MAX {
                usize::MAX
            } else {
                grid.cell_of_base[b]
            }
        }));
        // A particle couples only to particles within `reach`, at most `steps_along` base
        // cells along the long axis and `steps_across` across it (or across its periodic wrap)
        // away. Cells are sorted by their first base column, so cell j > i couples to cell i
        // only if j starts at most `steps_along` columns past i's last one; the band's
        // half-width is the largest j − i of the cells near enough along and across.
        let (cell_along, cell_across, period_along, period_across) = if grid.x_along {
            (
                lx / along as f64,
                ly / across as f64,
                per.period_x,
                per.period_y,
            )
        } else {
            (
                ly / along as f64,
                lx / across as f64,
                per.period_y,
                per.period_x,
            )
        };
        let steps_along = (reach / cell_along).ceil() as usize;
        let steps_across = (reach / cell_across).ceil() as usize;
        let blocks = &grid.blocks;
        let near_across = |[_, c0, s0]: [usize; 3], [_, c1, s1]: [usize; 3]| {
            // Base cells between the two blocks' rows [c, c + s − 1], directly or, on a
            // periodic short axis, with one shifted by its period.
            let (c0, e0, c1, e1) = (
                c0 as i64,
                (c0 + s0 - 1) as i64,
                c1 as i64,
                (c1 + s1 - 1) as i64,
            );
            let gap = |shift: i64| (c1 + shift - e0).max(c0 - (e1 + shift)).max(0);
            let period = across as i64;
            let gap = if period_across > 0.0 {
                gap(0).min(gap(period)).min(gap(-period))
            } else {
                gap(0)
            };
            gap <= steps_across as i64
        };
        let half_width = (0..nc)
            .map(|i| {
                let [a0, _, side] = blocks[i];
                let end = blocks.partition_point(|&[a, _, _]| a <= a0 + side - 1 + steps_along);
                (i + 1..end)
                    .rev()
                    .find(|&j| near_across(blocks[i], blocks[j]))
                    .map_or(0, |j| j - i)
            })
            .max()
            .unwrap_or(0);
        self.band = (period_along == 0.0 && 4 * half_width <= nc).then_some(half_width);
        // Counting sort of the particles by cell.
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
        let nc = self.cells();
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
        let nc = self.cells();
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
        let nc = self.cells();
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

/// How many doublings of the finest spacing a particle of diameter `d` is (rounded down, with
/// a little slack for the buffers' round-off; at most [`MAX_DEPTH`]).
fn particle_depth(d: f64, spacing: f64) -> u8 {
    let doublings = (d / spacing * 1.01).log2().floor();
    if doublings.is_finite() {
        doublings.clamp(0.0, MAX_DEPTH as f64) as u8
    } else {
        0
    }
}

impl BaseGrid {
    /// The block of `side` base cells a side from (a, c), as one cell if every particle in it
    /// may sit in a cell that wide (`side` = 2^depth), else as its four quarters.
    fn split_into_blocks(&mut self, a: usize, c: usize, side: usize, depth: u8) {
        let (a_end, c_end) = ((a + side).min(self.along), (c + side).min(self.across));
        let fits = (a..a_end).all(|a| {
            self.depth[a * self.across + c..a * self.across + c_end]
                .iter()
                .all(|&d| d >= depth)
        });
        if fits || side == 1 {
            self.blocks.push([a, c, side]);
            return;
        }
        let half = side / 2;
        for (da, dc) in [(0, 0), (0, half), (half, 0), (half, half)] {
            if a + da < self.along && c + dc < self.across {
                self.split_into_blocks(a + da, c + dc, half, depth - 1);
            }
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

    /// A simulation of the built-in `scene` at `spacing` after one step (the coarse level built).
    fn stepped(scene: &str, spacing: f64) -> Simulation {
        let set = [
            format!("particles.spacing={spacing}"),
            "output.vtk_interval=0.0".into(),
        ];
        let scene = Scene::load(scene).unwrap().with_overrides(&set).unwrap();
        let mut sim = Simulation::new(&scene).unwrap();
        sim.step().unwrap();
        sim
    }

    /// The coarse operator assembled straight into band storage is bitwise the one assembled
    /// densely (the same sums in the same order, the band's extra zeros never filled), and a
    /// band too narrow for the couplings falls back to the dense assembly: on `seed`'s uniform
    /// cells and on `re100-unconfined`'s cells of two sizes.
    #[test]
    fn the_band_assembly_is_the_dense_one() {
        for (scene, spacing) in [("seed", 0.2), ("re100-unconfined", 0.2)] {
            band_assembly_is_dense(&stepped(scene, spacing));
        }
    }

    fn band_assembly_is_dense(sim: &Simulation) {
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

    /// Every fluid particle sits in one cell, and a cell is at most twelve of its own particles'
    /// spacings wide: 2^k base cells (twelve of the finest spacings) a side only where each member
    /// is at least 2^k times the finest. In `re100-unconfined` (particles of 1, √2, 2 and 2√2 times
    /// the finest) the cells take two sizes, in `seed` (1 and √2) one.
    #[test]
    fn the_cells_follow_the_particles_size() {
        for (scene, sizes) in [("seed", 1), ("re100-unconfined", 2)] {
            let sim = stepped(scene, 0.2);
            let ps = &sim.particles;
            let spacing = sim.scene.particles.spacing;
            // Aggregated again: the step's end (strips, splits, merges) changed the particles.
            let reach = crate::kernel::WendlandC2::SUPPORT * sim.params.h_max;
            let mut level = sim.workspace.coarse.clone();
            level.aggregate(ps, sim.layout.bounds, sim.periodicity, spacing, reach);
            let mut seen = vec![0usize; ps.len()];
            let mut sides = std::collections::BTreeSet::new();
            for (c, &[_, _, side]) in level.grid.blocks.iter().enumerate() {
                sides.insert(side);
                for &i in &level.members[level.member_start[c]..level.member_start[c + 1]] {
                    let i = i as usize;
                    seen[i] += 1;
                    assert_eq!(level.cell_of[i], c);
                    assert!(
                        ps.diameter[i] * 1.01 >= side as f64 * spacing,
                        "{scene}: a particle of {} in a cell {side} base cells wide",
                        ps.diameter[i]
                    );
                }
            }
            for i in 0..ps.len() {
                let fluid = ps.kind[i] == Kind::Fluid;
                assert_eq!(seen[i], usize::from(fluid), "{scene}: particle {i}");
            }
            assert_eq!(sides.len(), sizes, "{scene}: cell sides {sides:?}");
            assert!(
                level.cells() <= COARSE_CELLS,
                "{scene}: {} cells",
                level.cells()
            );
        }
    }
}
