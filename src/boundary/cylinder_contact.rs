//! Last line of defence at the cylinder's surface: a fluid particle whose predicted position lies
//! inside the body is put back on the surface and loses the velocity component into it — the
//! collision handling that Ihmsen, Akinci, Gissler & Teschner 2010 ("Boundary handling and
//! adaptive time-stepping for PCISPH") add to PCISPH's wall particles.
//!
//! Why it is needed: the Adami wall holds the fluid off by the density constraint alone (the
//! walls' pressure follows the fluid's, so a wall pair of the difference-form pressure force
//! pushes by the pressure *difference* only). A particle driven at the surface faster than a
//! few steps of relaxation can stop — the rear vortex of the inflow jump to 3 U — slips between
//! the rings into the empty core, where nothing can bring it back. In ordinary runs the first
//! fluid layer sits half a spacing off the surface and the rule all but never fires (9 times
//! in the `seed` case's 10,000 steps of 17,900 particles, never in `re100-compact`'s). Every contact is
//! counted (`wall_contacts` in the run's totals and `summary.json`), and the momentum taken
//! from the fluid goes into the force on the cylinder, so the exchange stays exact.

use crate::geometry::Periodicity;
use crate::particles::{Kind, Particles};
use rayon::prelude::*;

/// What the contacts of one step did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Contacts {
    /// Fluid particles put back on the surface.
    pub count: usize,
    /// Momentum taken from the fluid by removing its velocity into the body (Σ m Δv): the
    /// cylinder receives it.
    pub impulse: [f64; 2],
}

/// The cylinder as the contact rule sees it.
#[derive(Debug, Clone, Copy)]
pub struct Body {
    pub center: [f64; 2],
    pub radius: f64,
}

/// Put every fluid particle whose predicted position (`xs`, `ys`) is inside `body` onto its
/// surface and remove the inward normal part of its predicted velocity (`vxs`, `vys`). The
/// particles' state at the step's start (`ps`) gives the direction for a particle predicted at
/// the very centre. Contacts are summed in index order (the same for any thread count).
pub fn push_out_of_body(
    ps: &Particles,
    body: Body,
    per: Periodicity,
    predicted: [&mut [f64]; 4],
) -> Contacts {
    let [xs, ys, vxs, vys] = predicted;
    let [cx, cy] = body.center;
    let inside: Vec<usize> = (0..ps.len())
        .into_par_iter()
        .filter(|&i| {
            if ps.kind[i] != Kind::Fluid {
                return false;
            }
            let (dx, dy) = per.delta(xs[i], ys[i], cx, cy);
            dx * dx + dy * dy < body.radius * body.radius
        })
        .collect();
    let mut contacts = Contacts::default();
    for i in inside {
        let (mut dx, mut dy) = per.delta(xs[i], ys[i], cx, cy);
        let mut r = dx.hypot(dy);
        if r < 1e-12 * body.radius {
            (dx, dy) = per.delta(ps.x[i], ps.y[i], cx, cy);
            r = dx.hypot(dy);
            if r == 0.0 {
                (dx, dy, r) = (1.0, 0.0, 1.0);
            }
        }
        let (nx, ny) = (dx / r, dy / r);
        let (x, y) = per.wrap(cx + body.radius * nx, cy + body.radius * ny);
        xs[i] = x;
        ys[i] = y;
        let inward = vxs[i] * nx + vys[i] * ny;
        if inward < 0.0 {
            vxs[i] -= inward * nx;
            vys[i] -= inward * ny;
            // The fluid loses m·(v·n) n; the body gains it.
            contacts.impulse[0] += ps.mass[i] * inward * nx;
            contacts.impulse[1] += ps.mass[i] * inward * ny;
        }
        contacts.count += 1;
    }
    contacts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::build_initial_particles;
    use crate::scene::Scene;

    /// A particle predicted inside is put on the surface with its inward velocity removed and the
    /// momentum booked; particles outside are not touched.
    #[test]
    fn a_particle_inside_is_put_back_on_the_surface() {
        let scene = Scene::load("re100-compact").unwrap();
        let (ps, layout, _) = build_initial_particles(&scene);
        let n = ps.len();
        let (mut xs, mut ys) = (ps.x.clone(), ps.y.clone());
        let (mut vxs, mut vys) = (vec![1.0; n], vec![0.0; n]);
        let i = (0..n).find(|&i| ps.kind[i] == Kind::Fluid).unwrap();
        // Moving at (−2, −1), predicted at (0.3, 0.2), r = 0.36 inside the radius 0.5.
        (xs[i], ys[i], vxs[i], vys[i]) = (0.3, 0.2, -2.0, -1.0);
        let before = (xs.clone(), ys.clone());
        let body = Body {
            center: [0.0, 0.0],
            radius: 0.5,
        };
        let c = push_out_of_body(
            &ps,
            body,
            layout.periodicity,
            [&mut xs, &mut ys, &mut vxs, &mut vys],
        );
        assert_eq!(c.count, 1);
        let r = xs[i].hypot(ys[i]);
        assert!((r - 0.5).abs() < 1e-12, "r = {r}");
        let (nx, ny) = (0.3 / 0.13f64.sqrt(), 0.2 / 0.13f64.sqrt());
        assert!((xs[i] / r - nx).abs() < 1e-12 && (ys[i] / r - ny).abs() < 1e-12);
        // No normal velocity left; the tangential part kept.
        assert!((vxs[i] * nx + vys[i] * ny).abs() < 1e-12);
        let tangential = |u: f64, v: f64| -u * ny + v * nx;
        assert!((tangential(vxs[i], vys[i]) - tangential(-2.0, -1.0)).abs() < 1e-12);
        // Momentum: what the fluid lost, the body gained.
        let m = ps.mass[i];
        assert!((c.impulse[0] - m * (-2.0 - vxs[i])).abs() < 1e-12);
        assert!((c.impulse[1] - m * (-1.0 - vys[i])).abs() < 1e-12);
        for k in (0..n).filter(|&k| k != i) {
            assert_eq!((xs[k], ys[k]), (before.0[k], before.1[k]));
        }
    }
}
