//! Inflow and outflow strips (x ends of the domain).
//!
//! * Inlet strip, `depth` ≥ 2h deep upstream of x_min: its particles move with the prescribed
//!   inflow (u(y), v); one that crosses x_min becomes fluid, and a new inlet particle is created
//!   one strip depth behind it, so the strip stays a full lattice.
//! * Outlet strip, downstream of x_max: a fluid particle crossing x_max becomes an outlet
//!   particle and is removed at the strip's end. Its velocity is the fluid's at the face
//!   point (x_max, y) of its height (zero normal gradient), plus the uniform streamwise
//!   correction that makes the flux out equal the flux in ([`OpenStrips::extrapolate_outflow`]);
//!   it moves along x only, so each height of the strip moves as one. Its pressure is the
//!   face's pressure at its height less the face's mean (`solver.outlet_pressure =
//!   "fixed-mean"`, the default; [`OutletFace`]), or the reference pressure 0 (`"reference"`).
//!   The strip thus follows the fluid both ways: it neither opens gaps in front of slow wake
//!   fluid nor piles up.
//! * Rule for flow back in through the outlet (a vortex pair leaving with its jet against the
//!   stream): an outlet particle carried half a diameter back inside becomes fluid again
//!   (counted), and a new outlet particle is made one strip depth behind it where no outlet
//!   particle is within half a diameter — the inlet's rule, run backwards. Holding the
//!   outlet's velocity at ≥ 10 % of the reference speed instead, so that the strip always
//!   drained, opened a void in front of such a jet: in the stability case
//!   `dipole-through-outlet` at d = 0.05 the density error reached the limit at the outlet at
//!   t = 3.07, as it did in the fine-only D/d = 20 cylinder run at t = 40 (`docs/stability.md`).
//! * Rule for fluid pushed back upstream across x_min: it is removed (and counted), since the
//!   inlet lattice owns that region.
//!
//! The inlet strip's pressure is extrapolated from the fluid like the walls' (zero gradient);
//! the outlet's as above (`extrapolate_boundary_pressure` in `pcisph.rs`).

use crate::geometry::Periodicity;
use crate::kernel::WendlandC2;
use crate::particles::{Kind, Particle, Particles};
use crate::scene::InflowProfile;

/// Mass and particle counts moved by one update.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StripExchange {
    pub mass_in: f64,
    pub mass_out: f64,
    pub entered: usize,
    pub left: usize,
    /// Fluid particles removed because they were pushed back across the inflow boundary.
    pub backflow_removed: usize,
    /// Outlet particles that flowed back across x_max and became fluid again.
    pub reentered: usize,
}

/// A fluid particle near the outlet face: position, smoothing length, velocity, index.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FaceFluid {
    y: f64,
    x: f64,
    h: f64,
    u: f64,
    v: f64,
    j: u32,
}

/// The fluid near the outlet face, sorted by height, and what is needed to weight it at a face
/// point (x_max, y).
struct FacePoints<'a> {
    near: &'a [FaceFluid],
    reach: f64,
    x_max: f64,
    period_y: f64,
}

impl FacePoints<'_> {
    /// Each fluid particle within reach of the face point (x_max, y), with its kernel weight
    /// there, the periodic images of the range included.
    fn visit(&self, y: f64, mut f: impl FnMut(&FaceFluid, f64)) {
        let shifts: &[f64] = if self.period_y > 0.0 {
            &[0.0, self.period_y, -self.period_y]
        } else {
            &[0.0]
        };
        for &shift in shifts {
            let (lo, hi) = (y - self.reach + shift, y + self.reach + shift);
            let first = self.near.partition_point(|c| c.y < lo);
            for c in self.near[first..].iter().take_while(|c| c.y <= hi) {
                let (dx, dy) = (self.x_max - c.x, y + shift - c.y);
                let w = WendlandC2::w(dx.hypot(dy), c.h);
                if w > 0.0 {
                    f(c, w);
                }
            }
        }
    }
}

/// The outlet face seen from each outlet particle at the step's start: the fluid particles
/// within reach of its face point (x_max, y) and their normalised kernel weights.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OutletFace {
    /// (outlet particle, first entry of its row), in index order.
    rows: Vec<(u32, u32)>,
    /// (fluid particle, weight), row after row.
    entries: Vec<(u32, f64)>,
}

impl OutletFace {
    fn clear(&mut self) {
        self.rows.clear();
        self.entries.clear();
    }

    /// Row k: its outlet particle and the (fluid particle, weight) entries of its face point.
    fn row(&self, k: usize) -> (usize, &[(u32, f64)]) {
        let (i, start) = self.rows[k];
        let end = self
            .rows
            .get(k + 1)
            .map_or(self.entries.len(), |r| r.1 as usize);
        (i as usize, &self.entries[start as usize..end])
    }

    /// The `fixed-mean` outlet pressure: each outlet particle with fluid at its face point
    /// gets the Shepard mean of the fluid pressures `p` there minus the mean of those over the
    /// outlet particles, written into `out` (the others keep theirs). Sequential sums, so the
    /// result does not depend on the thread count.
    pub fn fixed_mean_pressure(&self, p: &[f64], out: &mut [f64]) {
        if self.rows.is_empty() {
            return;
        }
        let mut sum = 0.0;
        for k in 0..self.rows.len() {
            let (i, row) = self.row(k);
            let value: f64 = row.iter().map(|&(j, w)| w * p[j as usize]).sum();
            out[i] = value;
            sum += value;
        }
        let mean = sum / self.rows.len() as f64;
        for &(i, _) in &self.rows {
            out[i as usize] -= mean;
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct OpenStrips {
    pub x_min: f64,
    pub x_max: f64,
    pub depth: f64,
    pub y_min: f64,
    pub y_max: f64,
    pub profile: InflowProfile,
    keep: Vec<bool>,
    /// The fluid near the outlet face, by height: scratch of one step.
    near_face: Vec<FaceFluid>,
    /// Outlet particles to make behind those that flowed back in: scratch of one step.
    copies: Vec<Particle>,
    /// Positions of the outlet particles, to test the copies for room: scratch of one step.
    strip_positions: Vec<[f64; 2]>,
}

impl OpenStrips {
    pub fn new(
        x_min: f64,
        x_max: f64,
        depth: f64,
        y_min: f64,
        y_max: f64,
        profile: InflowProfile,
    ) -> Self {
        OpenStrips {
            x_min,
            x_max,
            depth,
            y_min,
            y_max,
            profile,
            keep: Vec::new(),
            near_face: Vec::new(),
            copies: Vec::new(),
            strip_positions: Vec::new(),
        }
    }

    /// Prescribed velocity at height y for the current inflow (u, v).
    pub fn velocity_at(&self, y: f64, inflow: [f64; 2]) -> [f64; 2] {
        match self.profile {
            InflowProfile::Uniform => inflow,
            InflowProfile::Parabolic => {
                let eta =
                    (2.0 * (y - self.y_min) / (self.y_max - self.y_min) - 1.0).clamp(-1.0, 1.0);
                [1.5 * inflow[0] * (1.0 - eta * eta), inflow[1]]
            }
        }
    }

    /// Give every inlet particle the prescribed inflow.
    pub fn impose_inflow(&self, ps: &mut Particles, inflow: [f64; 2]) {
        for i in 0..ps.len() {
            if ps.kind[i] == Kind::Inlet {
                let [u, v] = self.velocity_at(ps.y[i], inflow);
                ps.vx[i] = u;
                ps.vy[i] = v;
            }
        }
    }

    /// Outlet velocity: the fluid's velocity at the outlet face, carried along x (zero
    /// gradient), plus the uniform streamwise correction that makes the flux out equal the
    /// flux in, `inflow_u` × the height (the mean of either inflow profile is its u).
    ///
    /// * Every outlet particle at height y gets the kernel-weighted (Shepard) mean of the
    ///   fluid's velocity at the face point (x_max, y), at the step's start; one that no fluid
    ///   reaches keeps its velocity. A function of y alone, so the particles of one height move
    ///   as one and the strip keeps its spacing whichever way the fluid crosses the face: a
    ///   particle's own Shepard mean varies with its depth, and under a jet running back in it
    ///   crowded the strip to twice the rest density within a strip's depth of travel.
    /// * The flux: in an incompressible flow past a fixed body what enters leaves, at every
    ///   instant. The face's velocity is that of the step's start, and the strip moves the
    ///   fluid in front of it like a piston: while the inflow accelerates (the start-up ramp, a
    ///   master's inflow change) only the pressure solve could make the fluid catch up, and at
    ///   D/d = 20 its ten iterations did not: the fluid lagged the ramp by a third at t = 0.6
    ///   and piled up at the inlet. The correction is zero in a steady state and leaves flow
    ///   back in through part of the face as it is.
    ///
    /// `face` receives, for each outlet particle that fluid reaches, the fluid particles at its
    /// face point and their normalised weights: what `solver.outlet_pressure = "fixed-mean"`
    /// takes the outlet's pressure from.
    pub fn extrapolate_outflow(
        &mut self,
        ps: &mut Particles,
        per: Periodicity,
        inflow_u: f64,
        face: &mut OutletFace,
    ) {
        // The fluid the face can see, sorted by height.
        self.near_face.clear();
        let mut reach = 0.0f64;
        for j in 0..ps.len() {
            if ps.kind[j] == Kind::Fluid && ps.x[j] > self.x_max - 2.0 * ps.h[j] {
                self.near_face.push(FaceFluid {
                    y: ps.y[j],
                    x: ps.x[j],
                    h: ps.h[j],
                    u: ps.vx[j],
                    v: ps.vy[j],
                    j: j as u32,
                });
                reach = reach.max(2.0 * ps.h[j]);
            }
        }
        self.near_face.sort_by(|a, b| a.y.total_cmp(&b.y));
        let near = &self.near_face;
        let at_face = FacePoints {
            near,
            reach,
            x_max: self.x_max,
            period_y: per.period_y,
        };
        // Σ W, Σ W u, Σ W v at the face point of height y.
        let face_sums = |y: f64| {
            let mut sums = [0.0; 3];
            at_face.visit(y, |c, w| {
                sums[0] += w;
                sums[1] += w * c.u;
                sums[2] += w * c.v;
            });
            sums
        };
        // The face's mean streamwise velocity, sampled at quarter-reach intervals in height.
        let height = self.y_max - self.y_min;
        let samples = (height / (0.25 * reach)).ceil().max(1.0) as usize;
        let (mut seen, mut sum_u) = (0usize, 0.0);
        for k in 0..samples {
            let [sw, su, _] = face_sums(self.y_min + (k as f64 + 0.5) * height / samples as f64);
            if sw > 0.0 {
                seen += 1;
                sum_u += su / sw;
            }
        }
        let correction = if seen > 0 {
            inflow_u - sum_u / seen as f64
        } else {
            0.0
        };
        face.clear();
        for i in 0..ps.len() {
            if ps.kind[i] != Kind::Outlet {
                continue;
            }
            // One visit gives the velocity sums and the pressure row's raw weights.
            let start = face.entries.len();
            let [mut sw, mut su, mut sv] = [0.0; 3];
            at_face.visit(ps.y[i], |c, w| {
                sw += w;
                su += w * c.u;
                sv += w * c.v;
                face.entries.push((c.j, w));
            });
            if sw > 0.0 {
                ps.vx[i] = su / sw + correction;
                ps.vy[i] = sv / sw;
                for entry in &mut face.entries[start..] {
                    entry.1 /= sw;
                }
                face.rows.push((i as u32, start as u32));
            }
        }
    }

    /// Convert particles that crossed x_min or x_max (either way at the outlet), create inlet
    /// particles behind those that entered and outlet particles behind those that flowed back
    /// in, and retire outlet particles past the strip's end. One place, once per step.
    pub fn exchange(&mut self, ps: &mut Particles, rho0: f64, per: Periodicity) -> StripExchange {
        let mut ex = StripExchange::default();
        let n = ps.len();
        self.keep.clear();
        self.keep.resize(n, true);
        let mut any_removed = false;
        for i in 0..n {
            match ps.kind[i] {
                Kind::Inlet if ps.x[i] >= self.x_min => {
                    let fresh = copy_at(ps, i, -self.depth, rho0);
                    ps.kind[i] = Kind::Fluid;
                    ex.mass_in += ps.mass[i];
                    ex.entered += 1;
                    ps.push(fresh);
                }
                // Half a diameter inside: a particle at the face, nudged back and forth, does
                // not switch between fluid and p = 0 boundary at every step.
                Kind::Outlet if ps.x[i] < self.x_max - 0.5 * ps.diameter[i] => {
                    let fresh = copy_at(ps, i, self.depth, rho0);
                    ps.kind[i] = Kind::Fluid;
                    ex.mass_in += ps.mass[i];
                    ex.reentered += 1;
                    self.copies.push(fresh);
                }
                Kind::Fluid if ps.x[i] > self.x_max => {
                    ps.kind[i] = Kind::Outlet;
                    ex.mass_out += ps.mass[i];
                    ex.left += 1;
                }
                Kind::Fluid if ps.x[i] < self.x_min => {
                    self.keep[i] = false;
                    any_removed = true;
                    ex.mass_out += ps.mass[i];
                    ex.backflow_removed += 1;
                }
                Kind::Outlet if ps.x[i] >= self.x_max + self.depth => {
                    self.keep[i] = false;
                    any_removed = true;
                }
                _ => {}
            }
        }
        // The copies behind particles that flowed back in. Where the strip's particles are not
        // a lattice (they came from the fluid), a particle can flow out and back in while none
        // leaves the strip's end: its copy would land on one still there, and each such round
        // trip crowded the strip further. A copy is made only where no outlet particle is
        // within half a diameter of it.
        if !self.copies.is_empty() {
            let strip = &mut self.strip_positions;
            strip.clear();
            strip.extend(
                (0..n)
                    .filter(|&j| ps.kind[j] == Kind::Outlet && self.keep[j])
                    .map(|j| [ps.x[j], ps.y[j]]),
            );
            for fresh in self.copies.drain(..) {
                let crowded = strip.iter().any(|&[x, y]| {
                    let (dx, dy) = per.delta(fresh.x, fresh.y, x, y);
                    dx * dx + dy * dy < 0.25 * fresh.diameter * fresh.diameter
                });
                if !crowded {
                    strip.push([fresh.x, fresh.y]);
                    ps.push(fresh);
                }
            }
        }
        if any_removed {
            self.keep.resize(ps.len(), true);
            ps.retain(&self.keep);
        }
        ex
    }
}

/// A strip particle's copy `dx` along x, at rest density, with no pressure or pressure
/// acceleration of its own: what replaces a strip particle that became fluid.
fn copy_at(ps: &Particles, i: usize, dx: f64, rho0: f64) -> Particle {
    let mut fresh: Particle = ps.get(i);
    fresh.x += dx;
    fresh.p = 0.0;
    fresh.rho = rho0;
    fresh.apx = 0.0;
    fresh.apy = 0.0;
    fresh.p_density = 0.0;
    fresh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabolic_profile_has_the_requested_mean() {
        let s = OpenStrips::new(0.0, 1.0, 0.3, 0.0, 2.0, InflowProfile::Parabolic);
        let n = 10_000;
        let mean: f64 = (0..n)
            .map(|k| s.velocity_at((k as f64 + 0.5) * 2.0 / n as f64, [1.0, 0.0])[0])
            .sum::<f64>()
            / n as f64;
        assert!((mean - 1.0).abs() < 1e-6, "{mean}");
        assert_eq!(s.velocity_at(1.0, [2.0, 0.0])[0], 3.0);
    }

    #[test]
    fn exchange_converts_spawns_and_retires() {
        let mut ps = Particles::default();
        let p = |kind, x| Particle {
            kind,
            x,
            mass: 1.0,
            ..Default::default()
        };
        ps.push(p(Kind::Inlet, 0.01)); // enters
        ps.push(p(Kind::Inlet, -0.1)); // stays
        ps.push(p(Kind::Fluid, 1.02)); // leaves
        ps.push(p(Kind::Outlet, 1.31)); // retired
        ps.push(p(Kind::Fluid, 0.5)); // stays
        let mut s = OpenStrips::new(0.0, 1.0, 0.3, 0.0, 1.0, InflowProfile::Uniform);
        let ex = s.exchange(&mut ps, 1.0, Periodicity::default());
        assert_eq!((ex.entered, ex.left), (1, 1));
        assert_eq!(ps.len(), 5);
        assert_eq!(
            ps.kind,
            vec![
                Kind::Fluid,
                Kind::Inlet,
                Kind::Outlet,
                Kind::Fluid,
                Kind::Inlet
            ]
        );
        assert!((ps.x[4] - (0.01 - 0.3)).abs() < 1e-12);
    }

    fn particle(kind: Kind, x: f64, y: f64) -> Particle {
        Particle {
            kind,
            x,
            y,
            mass: 1.0,
            diameter: 0.1,
            h: 0.13,
            ..Default::default()
        }
    }

    #[test]
    fn flow_back_through_the_outlet_becomes_fluid_with_a_copy_behind_unless_crowded() {
        let mut ps = Particles::default();
        ps.push(particle(Kind::Outlet, 0.94, 0.5)); // flows back in, a copy at 1.24
        ps.push(particle(Kind::Outlet, 0.93, 0.7)); // flows back in, but 1.23 is taken:
        ps.push(particle(Kind::Outlet, 1.22, 0.71)); // by this one, 0.014 from it
        ps.push(particle(Kind::Outlet, 0.97, 0.3)); // stays: less than half a diameter back in
        let mut s = OpenStrips::new(0.0, 1.0, 0.3, 0.0, 1.0, InflowProfile::Uniform);
        let ex = s.exchange(&mut ps, 1.0, Periodicity::default());
        assert_eq!((ex.reentered, ex.entered, ex.left), (2, 0, 0));
        assert_eq!(ex.mass_in, 2.0);
        assert_eq!(ps.len(), 5);
        assert_eq!(&ps.kind[..2], &[Kind::Fluid, Kind::Fluid]);
        assert_eq!(ps.kind[4], Kind::Outlet);
        assert!((ps.x[4] - 1.24).abs() < 1e-12 && ps.y[4] == 0.5);
    }

    #[test]
    fn fixed_mean_outlet_pressure_is_the_face_profile_less_its_mean() {
        let face = OutletFace {
            rows: vec![(3, 0), (4, 2), (5, 3)],
            entries: vec![(0, 0.5), (1, 0.5), (1, 1.0), (2, 1.0)],
        };
        let p = [1.0, 3.0, -4.0, 0.0, 0.0, 0.0, 7.0];
        let mut out = [9.0; 7];
        face.fixed_mean_pressure(&p, &mut out);
        // Face values 2, 3, −4 (mean 1/3); the fluid's entries are untouched.
        let third = 1.0 / 3.0;
        assert_eq!(&out[..3], &[9.0; 3]);
        for (o, v) in out[3..6]
            .iter()
            .zip([2.0 - third, 3.0 - third, -4.0 - third])
        {
            assert!((o - v).abs() < 1e-12, "{o} vs {v}");
        }
        assert_eq!(out[6], 9.0);
    }

    #[test]
    fn outlet_velocity_depends_on_height_alone() {
        // Fluid in a shear u = 1 + y, v = 0.1 y near the face x = 1; outlet particles at two
        // depths and two heights.
        let mut ps = Particles::default();
        for i in 0..10 {
            for j in 0..20 {
                let (x, y) = (0.75 + 0.025 * i as f64, 0.025 + 0.05 * j as f64);
                let mut p = particle(Kind::Fluid, x, y);
                (p.vx, p.vy) = (1.0 + y, 0.1 * y);
                ps.push(p);
            }
        }
        for (x, y) in [(1.05, 0.5), (1.25, 0.5), (1.05, 0.2), (1.25, 0.2)] {
            ps.push(particle(Kind::Outlet, x, y));
        }
        let mut s = OpenStrips::new(0.0, 1.0, 0.3, 0.0, 1.0, InflowProfile::Uniform);
        s.extrapolate_outflow(
            &mut ps,
            Periodicity::default(),
            1.5,
            &mut OutletFace::default(),
        );
        let n = ps.len();
        assert_eq!((ps.vx[n - 4], ps.vy[n - 4]), (ps.vx[n - 3], ps.vy[n - 3]));
        assert_eq!((ps.vx[n - 2], ps.vy[n - 2]), (ps.vx[n - 1], ps.vy[n - 1]));
        assert!((ps.vx[n - 4] - 1.5).abs() < 0.01, "{}", ps.vx[n - 4]);
        assert!((ps.vx[n - 2] - 1.2).abs() < 0.01, "{}", ps.vx[n - 2]);
        assert!((ps.vy[n - 4] - 0.05).abs() < 0.001, "{}", ps.vy[n - 4]);
        // Each outlet particle's face row: fluid only, weights summing to 1.
        let mut face = OutletFace::default();
        s.extrapolate_outflow(&mut ps, Periodicity::default(), 1.5, &mut face);
        assert_eq!(face.rows.len(), 4);
        for k in 0..face.rows.len() {
            let (i, row) = face.row(k);
            assert_eq!(ps.kind[i], Kind::Outlet);
            assert!(row.iter().all(|&(j, _)| ps.kind[j as usize] == Kind::Fluid));
            let sum: f64 = row.iter().map(|e| e.1).sum();
            assert!((sum - 1.0).abs() < 1e-12, "{sum}");
        }
    }
}
