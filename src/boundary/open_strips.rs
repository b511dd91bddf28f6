//! Inflow and outflow strips (x ends of the domain).
//!
//! * Inlet strip, `depth` ≥ 2h deep upstream of x_min: its particles move with the prescribed
//!   inflow (u(y), v); one that crosses x_min becomes fluid, and a new inlet particle is created
//!   one strip depth behind it, so the strip stays a full lattice.
//! * Outlet strip, downstream of x_max: a fluid particle crossing x_max becomes an outlet
//!   particle and is removed at the strip's end. Its velocity is extrapolated from the fluid
//!   (Shepard average over its fluid neighbours, zero normal gradient) while it has any, and
//!   kept once it has none; its streamwise part is held at ≥ 10 % of the reference speed so
//!   that the strip always drains. Its pressure is the reference pressure 0. The strip thus
//!   follows the fluid: it neither opens gaps in front of slow wake fluid nor piles up.
//! * Rule for fluid pushed back upstream across x_min: it is removed (and counted), since the
//!   inlet lattice owns that region.
//!
//! The inlet strip's pressure is extrapolated from the fluid like the walls' (zero gradient);
//! the outlet's is the reference pressure 0 (`extrapolate_boundary_pressure` in `pcisph.rs`).

use crate::geometry::PairTable;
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

    /// Outlet velocity extrapolated from the fluid at the step's start (zero gradient).
    pub fn extrapolate_outflow(&self, ps: &mut Particles, pairs: &PairTable, min_speed: f64) {
        for i in 0..ps.len() {
            if ps.kind[i] != Kind::Outlet {
                continue;
            }
            let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
            for q in pairs.of(i) {
                let j = q.j as usize;
                if ps.kind[j] == Kind::Fluid {
                    sw += q.w();
                    su += q.w() * ps.vx[j];
                    sv += q.w() * ps.vy[j];
                }
            }
            if sw > 0.0 {
                ps.vx[i] = su / sw;
                ps.vy[i] = sv / sw;
            }
            ps.vx[i] = ps.vx[i].max(min_speed);
        }
    }

    /// Convert particles that crossed x_min or x_max, create inlet particles behind those that
    /// entered, and retire outlet particles past the strip's end. One place, once per step.
    pub fn exchange(&mut self, ps: &mut Particles, rho0: f64) -> StripExchange {
        let mut ex = StripExchange::default();
        let n = ps.len();
        self.keep.clear();
        self.keep.resize(n, true);
        let mut any_removed = false;
        for i in 0..n {
            match ps.kind[i] {
                Kind::Inlet if ps.x[i] >= self.x_min => {
                    let mut fresh: Particle = ps.get(i);
                    fresh.x -= self.depth;
                    fresh.p = 0.0;
                    fresh.rho = rho0;
                    fresh.apx = 0.0;
                    fresh.apy = 0.0;
                    ps.kind[i] = Kind::Fluid;
                    ex.mass_in += ps.mass[i];
                    ex.entered += 1;
                    ps.push(fresh);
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
        if any_removed {
            self.keep.resize(ps.len(), true);
            ps.retain(&self.keep);
        }
        ex
    }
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
        let ex = s.exchange(&mut ps, 1.0);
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
}
