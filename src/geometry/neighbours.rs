//! Cell-linked-list neighbour search with periodic wrap, straight into the step's pair table.
//!
//! Built once per step at the step's start positions; every loop of the step (the K density
//! iterations, the walls, viscosity, shifting, the buffers' matching) runs over the pairs it
//! finds. Cells are half the finest particles' reach wide and each particle scans only the
//! cells its reach can touch (see [`NeighbourSearch::build`]). Each particle's pairs are in a
//! fixed order (row of cells by row, cells left to right, particle index within a cell), so
//! sums over them do not depend on the thread count. The scan writes each chunk of the pair
//! table as it goes: the pairs within the support h_i + h_j, with their kernel values, from the
//! separations it computes anyway.
//!
//! No skin and no second list: the pressure solve is linearised about the step's start (its
//! pairs are those of the start), and the one loop at the moved positions, the shifting, takes
//! the same pairs (see `solver::lind2012_shifting`). Lists with a skin covering the step's
//! motion held 1.43 times the pairs in `seed`, and the scan's blocks of cells were sized for
//! that longer reach.

use super::pairs::ROWS_PER_CHUNK;
use super::{Pair, PairTable, Periodicity};
use rayon::prelude::*;

/// The most cells of the finest reach a search lays out per particle before it falls back to
/// cells of the widest reach.
const MAX_SMALL_CELLS_PER_PARTICLE: usize = 64;

/// Axis-aligned box that the cell grid covers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridBounds {
    pub x_min: f64,
    pub x_max: f64,
    pub y_min: f64,
    pub y_max: f64,
}

#[derive(Debug, Clone, Default)]
pub struct NeighbourSearch {
    periodicity: Periodicity,
    // Cell grid.
    x0: f64,
    y0: f64,
    cell_w: f64,
    cell_h: f64,
    nx: usize,
    ny: usize,
    cell_start: Vec<u32>,
    cell_particles: Vec<u32>,
    /// Per cell: the largest h of the particles that can be in reach of one in it.
    h_near: Vec<f64>,
    /// (x, y, h) of `cell_particles`, in the same order.
    sorted: Vec<[f64; 3]>,
    h_near_scratch: HNearScratch,
}

/// The running maximum's arrays, kept between steps.
#[derive(Debug, Clone, Default)]
struct HNearScratch {
    own: Vec<f64>,
    rows: Vec<f64>,
    suffix: Vec<f64>,
}

/// What a search needs besides the positions and smoothing lengths: the largest smoothing
/// length present, the box the grid covers and its periodic axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchGrid {
    pub h_max: f64,
    pub bounds: GridBounds,
    pub periodicity: Periodicity,
}

impl NeighbourSearch {
    /// Fill the pair table of these positions: for every particle i, each j (i itself
    /// included) with |x_i − x_j| < h_i + h_j = 2h_ij (minimum image), with its kernel values.
    ///
    /// Cells are half the smallest particles' reach wide, and each particle scans the block of
    /// cells its own reach can touch, found from the largest h near it: where sizes mix, a fine
    /// particle away from coarse ones scans a 5 × 5 block of small cells (about 2 candidates
    /// per neighbour) instead of 3 × 3 cells sized for the coarse particles (about 6). A
    /// periodic axis too short for that block, or more than 64 small cells a particle, falls
    /// back to one cell per reach and 3 × 3 cells.
    pub fn build(
        &mut self,
        x: &[f64],
        y: &[f64],
        h: &[f64],
        grid: SearchGrid,
        pairs: &mut PairTable,
    ) {
        let blocks = self.grid(x, y, h, grid);
        self.scan(x, y, h, blocks, pairs);
    }

    /// Only the particles' order by cell, as [`Self::build`] would lay out its grid (see
    /// [`Self::cell_order`]), without the pairs.
    pub fn order_by_cell(&mut self, x: &[f64], y: &[f64], h: &[f64], grid: SearchGrid) -> &[u32] {
        self.grid(x, y, h, grid);
        &self.cell_particles
    }

    /// The cell grid of a build; true if the particles scan blocks of small cells, false if
    /// they fall back to 3 × 3 cells of the widest reach.
    fn grid(&mut self, x: &[f64], y: &[f64], h: &[f64], grid: SearchGrid) -> bool {
        let SearchGrid {
            h_max,
            bounds,
            periodicity,
        } = grid;
        let h_min = h.iter().copied().fold(h_max, f64::min);
        let widest = 2.0 * h_max;
        self.build_cells(x, y, h_min, bounds, periodicity);
        let rings = |width: f64| (widest / width).ceil() as usize;
        let (rx, ry) = (rings(self.cell_w), rings(self.cell_h));
        let fits = |periodic: bool, n: usize, r: usize| !periodic || n > 2 * r;
        // Small cells cost a few passes over the grid a step. Six √2 buffers (the coarsest
        // spacing 8 times the finest) in a 50 × 32 D domain lay out 17 of them a particle, and
        // their coarse particles scan 33 short rows of them; 3 × 3 cells of the widest reach
        // would hold about 3,900 candidates for a finest particle's 21 neighbours. Only a
        // grid far beyond that (a few fine particles in a vast domain) falls back.
        let blocks = fits(periodicity.period_x > 0.0, self.nx, rx)
            && fits(periodicity.period_y > 0.0, self.ny, ry)
            && self.nx * self.ny <= MAX_SMALL_CELLS_PER_PARTICLE * x.len() + 65_536;
        if blocks {
            self.largest_h_near(h, rx, ry);
            // Positions and h in cell order: the scan streams through them without indexing.
            let order = std::mem::take(&mut self.cell_particles);
            self.sorted.clear();
            self.sorted.par_extend(
                order
                    .par_iter()
                    .map(|&j| [x[j as usize], y[j as usize], h[j as usize]]),
            );
            self.cell_particles = order;
        } else {
            self.build_cells(x, y, widest, bounds, periodicity);
        }
        blocks
    }

    /// Fill the pair table from the grid, one chunk of particles per task.
    fn scan(&self, x: &[f64], y: &[f64], h: &[f64], blocks: bool, table: &mut PairTable) {
        let (chunks, rows) = table.chunks_for(x.len());
        rows.par_chunks_mut(ROWS_PER_CHUNK)
            .zip(chunks.par_iter_mut())
            .enumerate()
            .for_each(|(c, (rows, chunk))| {
                chunk.clear();
                for (l, row) in rows.iter_mut().enumerate() {
                    let i = c * ROWS_PER_CHUNK + l;
                    let (xi, yi, hi) = (x[i], y[i], h[i]);
                    let first = chunk.len() as u32;
                    let mut visit = |j: usize, dx: f64, dy: f64, hj: f64| {
                        let support = hi + hj;
                        let r2 = dx * dx + dy * dy;
                        if r2 < support * support {
                            // h_ij = (h_i + h_j) / 2, bitwise `kernel::pair_h`.
                            chunk.push(Pair::new(j as u32, dx, dy, r2, 0.5 * support));
                        }
                    };
                    if blocks {
                        self.for_each_in_reach(xi, yi, hi, &mut visit);
                    } else {
                        let per = self.periodicity;
                        self.for_each_candidate(xi, yi, |j| {
                            let (dx, dy) = per.delta(xi, yi, x[j], y[j]);
                            visit(j, dx, dy, h[j])
                        });
                    }
                    *row = [first, chunk.len() as u32];
                }
            });
        table.filled();
    }

    /// For every cell, the largest h of the particles within (rx, ry) cells of it (a separable
    /// running maximum): a bound on h_j for every j that can be in reach of a particle there.
    /// Each pass is [`window_max_of_rows`], O(cells) whatever the reach, so a deep hierarchy
    /// (coarse particles 8 times the finest, 16 rings of small cells) costs no more per cell
    /// than two levels.
    fn largest_h_near(&mut self, h: &[f64], rx: usize, ry: usize) {
        let (nx, ny) = (self.nx, self.ny);
        let p = self.periodicity;
        let HNearScratch { own, rows, suffix } = &mut self.h_near_scratch;
        own.resize(nx * ny, 0.0);
        let (cell_start, cell_particles) = (&self.cell_start, &self.cell_particles);
        own.par_iter_mut().enumerate().for_each(|(c, m)| {
            let (s, e) = (cell_start[c] as usize, cell_start[c + 1] as usize);
            *m = cell_particles[s..e]
                .iter()
                .map(|&j| h[j as usize])
                .fold(0.0, f64::max);
        });
        // Along x on the rows, then along y on the columns (the transposed rows).
        rows.resize(nx * ny, 0.0);
        window_max_of_rows(own, nx, rx, p.period_x > 0.0, rows, suffix);
        transpose(rows, nx, own);
        window_max_of_rows(own, ny, ry, p.period_y > 0.0, rows, suffix);
        self.h_near.resize(nx * ny, 0.0);
        transpose(rows, ny, &mut self.h_near);
    }

    /// Visit every particle j in the cells that (xi, yi) can reach with `reach` + h_j, h_j
    /// bounded by the largest h near its cell, with its separation (xi − x_j, yi − y_j) by the
    /// minimum image and its h_j. A wrapped cell's image shift is added once per cell instead of choosing
    /// the image per candidate: the same floating-point operation, d ± period, for every pair
    /// within reach (the only ones a caller keeps), so the result is bitwise that of
    /// [`Periodicity::delta`]. Each row of cells is one contiguous run of particles, or up to
    /// three where a periodic x axis wraps.
    #[inline]
    fn for_each_in_reach(
        &self,
        xi: f64,
        yi: f64,
        reach: f64,
        mut f: impl FnMut(usize, f64, f64, f64),
    ) {
        let p = self.periodicity;
        let (ux, vy) = self.cell_units(xi, yi);
        let (cx, cy) = self.clamp_to_cell(ux, vy);
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        let far = reach + self.h_near[cy * self.nx + cx];
        let rx = ceil_positive(far / self.cell_w);
        let ry = ceil_positive(far / self.cell_h);
        let (cx, cy) = (cx as i64, cy as i64);
        // The cells the box [x − far, x + far] × [y − far, y + far] touches, within the block
        // of rx, ry cells about the particle's own (no cell twice where an axis wraps). Where
        // the reach is not a whole number of cells (a fine particle near coarse ones, a coarse
        // one) that is a fifth fewer cells than the block. Particles outside the grid sit in
        // its edge cells, as if projected onto it, and a projection lengthens no distance: the
        // particle's own position is projected onto its cell as well. The margin covers the
        // rounding of the cell coordinates.
        let (fx, fy) = (
            far * (1.0 + 1e-9) / self.cell_w,
            far * (1.0 + 1e-9) / self.cell_h,
        );
        let u = ux.max(cx as f64).min((cx + 1) as f64);
        let v = vy.max(cy as f64).min((cy + 1) as f64);
        let (x_first, x_last) = (
            floor_to_i64(u - fx).max(cx - rx),
            floor_to_i64(u + fx).min(cx + rx),
        );
        let (y_first, y_last) = (
            floor_to_i64(v - fy).max(cy - ry),
            floor_to_i64(v + fy).min(cy + ry),
        );
        // The x range as up to three runs of cells (first, last, image shift), in order.
        let mut runs = [(0i64, -1i64, 0.0f64); 3];
        if p.period_x > 0.0 {
            runs[0] = (x_first + nx, nx - 1, p.period_x);
            runs[1] = (x_first.max(0), x_last.min(nx - 1), 0.0);
            runs[2] = (0, x_last - nx, -p.period_x);
        } else {
            runs[1] = (x_first.max(0), x_last.min(nx - 1), 0.0);
        }
        for m in y_first..=y_last {
            let (row, sy) = if m < 0 {
                if p.period_y <= 0.0 {
                    continue;
                }
                (m + ny, p.period_y)
            } else if m >= ny {
                if p.period_y <= 0.0 {
                    continue;
                }
                (m - ny, -p.period_y)
            } else {
                (m, 0.0)
            };
            for &(first, last, sx) in runs.iter().filter(|r| r.0 <= r.1) {
                let c0 = (row * nx + first) as usize;
                let c1 = (row * nx + last) as usize;
                let (s, e) = (
                    self.cell_start[c0] as usize,
                    self.cell_start[c1 + 1] as usize,
                );
                for (&j, &[xj, yj, hj]) in self.cell_particles[s..e].iter().zip(&self.sorted[s..e])
                {
                    // + 0.0 leaves d as it is (d = xi − xj is never −0.0 here but for
                    // coincident points at ∓0, whose r² is 0 either way).
                    f(j as usize, (xi - xj) + sx, (yi - yj) + sy, hj);
                }
            }
        }
    }

    /// Only the cell grid (no pairs): cells at least `cell` wide, for point queries
    /// with [`Self::for_each_candidate`] within that distance.
    pub fn build_cells(
        &mut self,
        x: &[f64],
        y: &[f64],
        cell: f64,
        b: GridBounds,
        periodicity: Periodicity,
    ) {
        self.periodicity = periodicity;
        let p = self.periodicity;
        let axis = |min: f64, max: f64, period: f64| -> (f64, f64, usize) {
            if period > 0.0 {
                let n = ((period / cell).floor() as usize).max(1);
                (min, period / n as f64, n)
            } else {
                let n = (((max - min) / cell).ceil() as usize).max(1);
                (min, cell, n)
            }
        };
        let (x0, w, nx) = axis(b.x_min, b.x_max, p.period_x);
        let (y0, hgt, ny) = axis(b.y_min, b.y_max, p.period_y);
        self.x0 = x0;
        self.y0 = y0;
        self.cell_w = w;
        self.cell_h = hgt;
        self.nx = nx;
        self.ny = ny;
        // Counting sort of particles by cell; stable, so each cell lists its particles in index order.
        let ncell = nx * ny;
        self.cell_start.clear();
        self.cell_start.resize(ncell + 1, 0);
        let grid = &*self;
        let cells: Vec<u32> = x
            .par_iter()
            .zip(y)
            .map(|(&xi, &yi)| grid.cell_of(xi, yi) as u32)
            .collect();
        for &c in &cells {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_particles.clear();
        self.cell_particles.resize(x.len(), 0);
        let mut fill = self.cell_start.clone();
        for (i, &c) in cells.iter().enumerate() {
            self.cell_particles[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
    }

    /// The position in cell units, (x − x0) / w and (y − y0) / h, not clamped to the grid.
    #[inline(always)]
    fn cell_units(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.x0) / self.cell_w, (y - self.y0) / self.cell_h)
    }

    #[inline(always)]
    fn cell_coords(&self, x: f64, y: f64) -> (usize, usize) {
        let (cx, cy) = self.cell_units(x, y);
        self.clamp_to_cell(cx, cy)
    }

    /// The cell of a position in cell units, positions beyond the grid in its edge cells.
    #[inline(always)]
    fn clamp_to_cell(&self, cx: f64, cy: f64) -> (usize, usize) {
        // No floor (a libm call per particle on baseline x86-64): negative coordinates clamp to
        // cell 0, and for c ≥ 0 the cast truncates, which is the floor.
        let clamp = |c: f64, n: usize| -> usize {
            if c.is_nan() || c < 0.0 {
                0
            } else if c as usize >= n {
                n - 1
            } else {
                c as usize
            }
        };
        (clamp(cx, self.nx), clamp(cy, self.ny))
    }

    #[inline(always)]
    fn cell_of(&self, x: f64, y: f64) -> usize {
        let (cx, cy) = self.cell_coords(x, y);
        cy * self.nx + cx
    }

    /// Visit every particle in the 3×3 block of cells around (x, y), wrapping periodic axes.
    /// Every particle within one cell width of the point is visited exactly once.
    #[inline]
    pub fn for_each_candidate(&self, x: f64, y: f64, mut f: impl FnMut(usize)) {
        let (cx, cy) = self.cell_coords(x, y);
        let px = self.periodicity.period_x > 0.0;
        let py = self.periodicity.period_y > 0.0;
        let mut ys = [usize::MAX; 3];
        let mut xs = [usize::MAX; 3];
        for (k, off) in [-1i64, 0, 1].iter().enumerate() {
            ys[k] = neighbour_cell(cy, *off, self.ny, py);
            xs[k] = neighbour_cell(cx, *off, self.nx, px);
        }
        dedupe(&mut ys);
        dedupe(&mut xs);
        for &ncy in ys.iter().filter(|&&c| c != usize::MAX) {
            for &ncx in xs.iter().filter(|&&c| c != usize::MAX) {
                let c = ncy * self.nx + ncx;
                let (s, e) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                for &j in &self.cell_particles[s..e] {
                    f(j as usize);
                }
            }
        }
    }

    /// Particle indices sorted by cell: a memory-friendly order to permute the particles into.
    pub fn cell_order(&self) -> &[u32] {
        &self.cell_particles
    }

    pub fn periodicity(&self) -> Periodicity {
        self.periodicity
    }
}

/// `out[c]` = the largest `row[k]` with |k − c| ≤ r (k wrapped where periodic, else only k in
/// the row; 0 if none), for every row of `width` cells of `rows`: van Herk's and Gil and
/// Werman's running maximum. The row, padded by r cells each side, is cut into blocks of
/// 2r + 1; each window spans the end of one block and the start of the next, so it is the
/// larger of one suffix maximum and one prefix maximum, whatever r. A maximum is one of its
/// values, so the result is bitwise that of the direct one.
fn window_max_of_rows(
    rows: &[f64],
    width: usize,
    r: usize,
    periodic: bool,
    out: &mut [f64],
    suffix: &mut Vec<f64>,
) {
    debug_assert!(!periodic || width > 2 * r, "a window wraps at most once");
    let padded = width + 2 * r;
    let count = rows.len() / width;
    suffix.resize(count * padded, 0.0);
    let block = 2 * r + 1;
    out.par_chunks_mut(width)
        .zip(rows.par_chunks(width))
        .zip(suffix.par_chunks_mut(padded))
        .for_each(|((out, row), suffix)| {
            // Cell k of the padded row (no division: a periodic row is longer than 2r).
            let at = |k: usize| -> f64 {
                match k.checked_sub(r) {
                    Some(i) if i < width => row[i],
                    Some(i) if periodic => row[i - width],
                    None if periodic => row[k + width - r],
                    _ => 0.0,
                }
            };
            // Both maxima start afresh at each block's start (the values are ≥ 0).
            for (start, block_suffix) in (0..padded).step_by(block).zip(suffix.chunks_mut(block)) {
                let mut largest = 0.0f64;
                for (o, m) in block_suffix.iter_mut().enumerate().rev() {
                    largest = largest.max(at(start + o));
                    *m = largest;
                }
            }
            // The window of cell c is padded cells c ..= c + 2r; the prefix runs to its end.
            for start in (0..padded).step_by(block) {
                let mut prefix = 0.0f64;
                for k in start..(start + block).min(padded) {
                    prefix = prefix.max(at(k));
                    if let Some(c) = (k + 1).checked_sub(block) {
                        out[c] = suffix[c].max(prefix);
                    }
                }
            }
        });
}

/// `to` = `from` transposed: `from` holds rows of `width`, `to` its columns as rows.
fn transpose(from: &[f64], width: usize, to: &mut [f64]) {
    let height = from.len() / width;
    to.par_chunks_mut(height)
        .enumerate()
        .for_each(|(c, column)| {
            for (r, v) in column.iter_mut().enumerate() {
                *v = from[r * width + c];
            }
        });
}

fn neighbour_cell(c: usize, off: i64, n: usize, periodic: bool) -> usize {
    let k = c as i64 + off;
    if periodic {
        k.rem_euclid(n as i64) as usize
    } else if k < 0 || k >= n as i64 {
        usize::MAX
    } else {
        k as usize
    }
}

/// Mark repeated cells (a periodic axis with fewer than 3 cells) so each is visited once.
fn dedupe(c: &mut [usize; 3]) {
    if c[1] == c[0] {
        c[1] = usize::MAX;
    }
    if c[2] == c[0] || c[2] == c[1] {
        c[2] = usize::MAX;
    }
}

/// ⌊t⌋ for |t| < 2⁶³, without the libm call `f64::floor` is on baseline x86-64 (four per
/// particle in the search).
#[inline(always)]
fn floor_to_i64(t: f64) -> i64 {
    let r = t as i64;
    r - i64::from((r as f64) > t)
}

/// ⌈t⌉ for a finite t ≥ 0, without the libm call `f64::ceil` is on baseline x86-64 (once per
/// particle in the search).
#[inline(always)]
fn ceil_positive(t: f64) -> i64 {
    let r = t as i64;
    r + i64::from((r as f64) < t)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::test_random::uniform as rng;

    #[test]
    fn floor_to_i64_is_the_floor() {
        let mut seed = 11u64;
        for t in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            2.5,
            -2.5,
            3.0 - 1e-15,
            -3.0 + 1e-15,
            -1e-300,
            1e9 + 0.5,
        ] {
            assert_eq!(floor_to_i64(t), t.floor() as i64, "{t}");
        }
        for _ in 0..1000 {
            let t = 200.0 * (rng(&mut seed) - 0.5);
            assert_eq!(floor_to_i64(t), t.floor() as i64, "{t}");
        }
    }

    #[test]
    fn ceil_positive_is_the_ceiling() {
        let mut seed = 7u64;
        for t in [
            0.0,
            1.0,
            2.0,
            0.5,
            1e-300,
            3.0 - 1e-15,
            3.0 + 1e-15,
            1e9 + 0.5,
        ] {
            assert_eq!(ceil_positive(t), t.ceil() as i64, "{t}");
        }
        for _ in 0..10_000 {
            let t = 50.0 * rng(&mut seed);
            assert_eq!(ceil_positive(t), t.ceil() as i64, "{t}");
        }
    }

    /// The running maximum equals the direct one, bitwise, for any reach: wider than the row
    /// where the axis is open, up to just under half of it where it wraps.
    #[test]
    fn window_max_is_the_direct_maximum() {
        let mut seed = 3u64;
        for width in [1usize, 2, 5, 17, 64] {
            let rows: Vec<f64> = (0..3 * width)
                .map(|_| {
                    let v = rng(&mut seed);
                    if v < 0.3 {
                        0.0
                    } else {
                        v
                    }
                })
                .collect();
            for periodic in [false, true] {
                let widest = if periodic { (width - 1) / 2 } else { width + 3 };
                for r in 0..=widest {
                    let (mut out, mut suffix) = (vec![0.0; rows.len()], vec![]);
                    window_max_of_rows(&rows, width, r, periodic, &mut out, &mut suffix);
                    for (row, got) in rows.chunks(width).zip(out.chunks(width)) {
                        for c in 0..width {
                            let (c, r, w) = (c as i64, r as i64, width as i64);
                            let want = (c - r..=c + r)
                                .filter_map(|k| {
                                    if periodic {
                                        Some(row[k.rem_euclid(w) as usize])
                                    } else {
                                        (0..w).contains(&k).then(|| row[k as usize])
                                    }
                                })
                                .fold(0.0, f64::max);
                            assert_eq!(
                                got[c as usize].to_bits(),
                                want.to_bits(),
                                "{width} {periodic} {r} {c}"
                            );
                        }
                    }
                }
            }
        }
        let from: Vec<f64> = (0..12).map(|v| v as f64).collect();
        let mut to = vec![0.0; 12];
        transpose(&from, 4, &mut to);
        assert_eq!(
            to,
            [0.0, 4.0, 8.0, 1.0, 5.0, 9.0, 2.0, 6.0, 10.0, 3.0, 7.0, 11.0]
        );
    }

    /// Every j with |x_i − x_j| < h_i + h_j (minimum image), by brute force, sorted.
    fn brute_force(x: &[f64], y: &[f64], h: &[f64], p: Periodicity, i: usize) -> Vec<u32> {
        (0..x.len())
            .filter(|&j| {
                let (dx, dy) = p.delta(x[i], y[i], x[j], y[j]);
                let reach = h[i] + h[j];
                dx * dx + dy * dy < reach * reach
            })
            .map(|j| j as u32)
            .collect()
    }

    /// Two particle sizes mixed everywhere.
    fn mixed(i: usize, _x: f64, _y: f64) -> f64 {
        if i % 3 == 0 {
            0.14
        } else {
            0.1
        }
    }

    /// Fine particles in a band, coarse ones (twice the size) around it, as in a
    /// multi-resolution run: fine particles far from coarse ones scan a smaller block.
    fn regions(_i: usize, x: f64, y: f64) -> f64 {
        if (0.8..2.2).contains(&x) && (0.5..1.5).contains(&y) {
            0.07
        } else {
            0.14
        }
    }

    fn check_against_brute_force(period_x: f64, period_y: f64, n: usize) {
        check_sizes_against_brute_force(period_x, period_y, n, mixed);
        check_sizes_against_brute_force(period_x, period_y, 2 * n, regions);
    }

    /// Particle i's pairs are exactly its neighbours by brute force, each pair with the
    /// minimum-image separation and the kernel at h_ij computed on its own.
    fn assert_pairs_of(
        pairs: &PairTable,
        p: Periodicity,
        x: &[f64],
        y: &[f64],
        h: &[f64],
        i: usize,
    ) {
        let mut got: Vec<u32> = pairs.of(i).iter().map(|q| q.j).collect();
        got.sort();
        assert_eq!(
            got,
            brute_force(x, y, h, p, i),
            "particle {i} at ({}, {})",
            x[i],
            y[i]
        );
        for q in pairs.of(i) {
            let j = q.j as usize;
            let (dx, dy) = p.delta(x[i], y[i], x[j], y[j]);
            let r2 = dx * dx + dy * dy;
            let want = Pair::new(q.j, dx, dy, r2, crate::kernel::pair_h(h[i], h[j]));
            assert_eq!(*q, want, "pair ({i}, {j})");
        }
    }

    fn check_sizes_against_brute_force(
        period_x: f64,
        period_y: f64,
        n: usize,
        size: fn(usize, f64, f64) -> f64,
    ) {
        let mut s = 0x9E3779B97F4A7C15u64;
        let (w, hgt) = (3.0, 2.0);
        let x: Vec<f64> = (0..n).map(|_| w * rng(&mut s)).collect();
        let y: Vec<f64> = (0..n).map(|_| hgt * rng(&mut s)).collect();
        let h: Vec<f64> = (0..n).map(|i| size(i, x[i], y[i])).collect();
        let h_max = h.iter().copied().fold(0.0, f64::max);
        let p = Periodicity {
            x_min: 0.0,
            period_x,
            y_min: 0.0,
            period_y,
        };
        let mut search = NeighbourSearch::default();
        let b = GridBounds {
            x_min: 0.0,
            x_max: w,
            y_min: 0.0,
            y_max: hgt,
        };
        let mut pairs = PairTable::default();
        let grid = SearchGrid {
            h_max,
            bounds: b,
            periodicity: p,
        };
        search.build(&x, &y, &h, grid, &mut pairs);
        let mut total = 0;
        for i in 0..n {
            assert_pairs_of(&pairs, p, &x, &y, &h, i);
            total += pairs.of(i).len();
        }
        assert_eq!(pairs.len(), total);
    }

    /// The 3 × 2 box of these tests, periodic in y, as a search sees it.
    fn box_periodic_in_y(h_max: f64) -> (Periodicity, SearchGrid) {
        let p = Periodicity {
            x_min: 0.0,
            period_x: 0.0,
            y_min: 0.0,
            period_y: 2.0,
        };
        let bounds = GridBounds {
            x_min: 0.0,
            x_max: 3.0,
            y_min: 0.0,
            y_max: 2.0,
        };
        let grid = SearchGrid {
            h_max,
            bounds,
            periodicity: p,
        };
        (p, grid)
    }

    /// Four levels in a box (h from 0.01 to 0.08, the ratio of six √2 buffers): more cells
    /// than the search once allowed, still scanned as blocks of small cells, pairs as by brute
    /// force.
    #[test]
    fn a_deep_hierarchy_scans_small_cells() {
        let mut s = 0xD1CEu64;
        let n = 3000;
        let x: Vec<f64> = (0..n).map(|_| 3.0 * rng(&mut s)).collect();
        let y: Vec<f64> = (0..n).map(|_| 2.0 * rng(&mut s)).collect();
        let h: Vec<f64> = (0..n)
            .map(|i| {
                let r = ((x[i] - 1.5).powi(2) + (y[i] - 1.0).powi(2)).sqrt();
                0.01 * 2f64.powi((r / 0.3).floor().min(3.0) as i32)
            })
            .collect();
        let (p, grid) = box_periodic_in_y(0.08);
        let mut search = NeighbourSearch::default();
        assert!(search.grid(&x, &y, &h, grid), "blocks of small cells");
        assert!(search.nx * search.ny > 8 * n + 4096);
        let mut pairs = PairTable::default();
        search.build(&x, &y, &h, grid, &mut pairs);
        for i in 0..n {
            assert_pairs_of(&pairs, p, &x, &y, &h, i);
        }
    }

    /// The pairs of a whole multi-resolution scene (walls, strips, two sizes, buffer pairs),
    /// its particles jostled by up to 0.4 d and wrapped: every pair within reach is found, as
    /// by brute force.
    #[test]
    fn seed_scene_pairs_equal_brute_force() {
        use crate::geometry::build_initial_particles;
        use crate::scene::Scene;
        let scene = Scene::load("seed").unwrap();
        let (mut ps, layout, _) = build_initial_particles(&scene);
        let d = scene.particles.spacing;
        let mut s = 0x2545F4914F6CDD1Du64;
        let per = layout.periodicity;
        for i in 0..ps.len() {
            let (x, y) = per.wrap(
                ps.x[i] + 0.8 * d * (rng(&mut s) - 0.5),
                ps.y[i] + 0.8 * d * (rng(&mut s) - 0.5),
            );
            ps.x[i] = x;
            ps.y[i] = y;
        }
        let h_max = ps.h.iter().copied().fold(0.0, f64::max);
        let mut search = NeighbourSearch::default();
        let grid = SearchGrid {
            h_max,
            bounds: layout.bounds,
            periodicity: per,
        };
        let mut pairs = PairTable::default();
        search.build(&ps.x, &ps.y, &ps.h, grid, &mut pairs);
        for i in (0..ps.len()).step_by(5) {
            assert_pairs_of(&pairs, per, &ps.x, &ps.y, &ps.h, i);
        }
    }

    /// Particles beyond the grid's box (an axis that is not periodic) sit in its edge cells:
    /// every pair within reach is still found, between two outside particles as well.
    #[test]
    fn finds_pairs_beyond_the_grid() {
        let mut s = 0x51F15EEDu64;
        let n = 1200;
        let x: Vec<f64> = (0..n).map(|_| 4.0 * rng(&mut s) - 0.5).collect();
        let y: Vec<f64> = (0..n).map(|_| 2.0 * rng(&mut s)).collect();
        let h: Vec<f64> = (0..n).map(|i| regions(i, x[i], y[i])).collect();
        let (p, grid) = box_periodic_in_y(0.14);
        let mut search = NeighbourSearch::default();
        let mut pairs = PairTable::default();
        search.build(&x, &y, &h, grid, &mut pairs);
        for i in 0..n {
            assert_pairs_of(&pairs, p, &x, &y, &h, i);
        }
    }

    #[test]
    fn equals_brute_force_periodic_in_y() {
        check_against_brute_force(0.0, 2.0, 1500);
    }

    #[test]
    fn equals_brute_force_periodic_in_x_and_y() {
        check_against_brute_force(3.0, 2.0, 1500);
    }

    #[test]
    fn equals_brute_force_without_periodicity() {
        check_against_brute_force(0.0, 0.0, 800);
    }

    #[test]
    fn small_periodic_box_has_no_duplicates() {
        // 1 cell across a period: the 3×3 stencil would visit one cell twice without dedupe.
        let x = vec![0.1, 0.5, 0.55];
        let y = vec![0.1, 0.12, 0.3];
        let h = vec![0.2; 3];
        let p = Periodicity {
            x_min: 0.0,
            period_x: 0.7,
            y_min: 0.0,
            period_y: 0.7,
        };
        let mut search = NeighbourSearch::default();
        let b = GridBounds {
            x_min: 0.0,
            x_max: 0.7,
            y_min: 0.0,
            y_max: 0.7,
        };
        let mut pairs = PairTable::default();
        let grid = SearchGrid {
            h_max: 0.2,
            bounds: b,
            periodicity: p,
        };
        search.build(&x, &y, &h, grid, &mut pairs);
        let mut l0: Vec<u32> = pairs.of(0).iter().map(|q| q.j).collect();
        l0.sort();
        assert_eq!(l0, vec![0, 1, 2]);
        // The fallback scan (3 × 3 cells, an image per candidate) fills the pairs too.
        for i in 0..3 {
            assert_pairs_of(&pairs, p, &x, &y, &h, i);
        }
        assert_eq!(pairs.len(), 9);
    }
}
