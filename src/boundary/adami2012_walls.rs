//! No-slip wall particles after Adami, Hu & Adams 2012 ("A generalized wall boundary condition
//! for smoothed particle hydrodynamics"). Each wall particle takes the Shepard average ṽ of
//! its fluid neighbours' velocities and presents v_w = 2 v_wall − ṽ to the fluid's viscous and
//! velocity-gradient sums (the wall is at rest in the cylinder's frame, v_wall = 0). Its pressure
//! is extrapolated in the same way, with the hydrostatic correction (see
//! `solver::pcisph::extrapolate_boundary_pressure`); its density is held at ρ0.

use crate::geometry::PairTable;
use crate::particles::{Kind, Particles};
use rayon::prelude::*;

/// The velocity each particle presents to its neighbours: its own, or for walls the mirrored
/// no-slip velocity 2 v_wall − ṽ.
pub fn interaction_velocities(ps: &Particles, pairs: &PairTable, out: &mut Vec<[f64; 2]>) {
    out.resize(ps.len(), [0.0; 2]);
    out.par_iter_mut().enumerate().for_each(|(i, v)| {
        if ps.kind[i] != Kind::Wall {
            *v = [ps.vx[i], ps.vy[i]];
            return;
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
        let wall_velocity = [0.0, 0.0];
        *v = if sw > 0.0 {
            [
                2.0 * wall_velocity[0] - su / sw,
                2.0 * wall_velocity[1] - sv / sw,
            ]
        } else {
            wall_velocity
        };
    });
}
