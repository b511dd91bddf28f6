//! The initial particles of a scene: a square lattice of fluid, rings of wall particles inside
//! the cylinder, wall layers for channel walls, and the inflow and outflow strips.
//!
//! Every boundary is at least one kernel support (2h) deep, so that no fluid particle sees a
//! truncated neighbourhood.

use super::neighbours::GridBounds;
use super::Periodicity;
use crate::multiresolution::split_merge::split;
use crate::multiresolution::{Regions, Zone};
use crate::particles::{Kind, Particle, Particles};
use crate::scene::{Scene, XBoundary, YBoundary};
use std::f64::consts::PI;

/// Geometry derived from the scene that the solver needs after set-up.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Lattice spacings (the spacing adjusted so that the domain holds a whole number of particles).
    pub dx: f64,
    pub dy: f64,
    /// Depth of the inflow and outflow strips (a whole number of lattice layers ≥ 2h).
    pub strip_depth: f64,
    /// Box that every particle lies in (domain plus strips and walls).
    pub bounds: GridBounds,
    pub periodicity: Periodicity,
}

/// Number of lattice layers needed to cover one kernel support.
pub fn layers_for_support(h: f64, spacing: f64) -> usize {
    ((2.0 * h / spacing) - 1e-9).ceil() as usize
}

/// The initial particles and the layout. With buffers, each resolution level fills its region
/// with its own lattice (aligned to the domain, so that it is periodic), and each buffer is
/// filled with its coarse level's lattice split into pairs (as if every particle had just
/// entered). Strips and channel walls continue the outermost level's lattice.
/// Returns the particles, the layout and the number of pairs made.
pub fn build_initial_particles(scene: &Scene) -> (Particles, Layout, u32) {
    let dom = &scene.domain;
    let rho0 = scene.fluid.density;
    let h_factor = scene.particles.h_factor;
    let regions = Regions::from_scene(scene);
    let periodicity = Periodicity {
        x_min: dom.x_min,
        period_x: if dom.x_boundary == XBoundary::Periodic {
            dom.width()
        } else {
            0.0
        },
        y_min: dom.y_min,
        period_y: if dom.y_boundary == YBoundary::Periodic {
            dom.height()
        } else {
            0.0
        },
    };
    // Lattice of one level: spacing adjusted so that the domain holds whole rows and columns.
    let lattice_of = |level: usize| {
        let d = scene.level_diameter(level);
        let nx = (dom.width() / d).round().max(1.0) as usize;
        let ny = (dom.height() / d).round().max(1.0) as usize;
        (d, nx, ny, dom.width() / nx as f64, dom.height() / ny as f64)
    };
    let site = |kind, x, y, level: usize, d: f64, mass: f64| Particle {
        kind,
        x,
        y,
        mass,
        diameter: d,
        h: h_factor * d,
        rho: rho0,
        level: level as u8,
        ..Default::default()
    };

    let mut ps = Particles::default();
    let inside_cylinder = |x: f64, y: f64| -> bool {
        scene.cylinder.as_ref().is_some_and(|c| {
            let r = ((x - c.center[0]).powi(2) + (y - c.center[1]).powi(2)).sqrt();
            // Fluid centres stay a little off the surface: the outermost wall ring is at R − d/2.
            r < 0.5 * c.diameter + 0.4 * scene.particles.spacing
        })
    };
    // Buffer k is filled with the coarse lattice (level k + 1) split into pairs, as far as a
    // coarse cell fits (ε ≤ l − d_L/2); the fine lattice (level k) fills the rest up to the
    // pairs, keeping one mean diameter from them, so that the two lattices neither overlap
    // (a density spike) nor leave a gap wider than a lattice row.
    let pair_site = |k: usize, x: f64, y: f64| match regions.zone(x, y) {
        Zone::Buffer { k: kb, eps } if kb == k => {
            eps <= regions.buffers[k].width - 0.5 * regions.buffers[k].coarse_diameter
        }
        _ => false,
    };
    let clear_of_pairs = |k: usize, x: f64, y: f64, d: f64| -> bool {
        let (dc, nxc, nyc, dxc, dyc) = lattice_of(k + 1);
        let keep_off = 0.5 * (dc + d) * 0.7;
        let (ic, jc) = (
            ((x - dom.x_min) / dxc - 0.5).round() as i64,
            ((y - dom.y_min) / dyc - 0.5).round() as i64,
        );
        for di in -2..=2 {
            for dj in -2..=2 {
                let (i, j) = (ic + di, (jc + dj).rem_euclid(nyc as i64));
                if i < 0 || i >= nxc as i64 {
                    continue;
                }
                let xc = dom.x_min + (i as f64 + 0.5) * dxc;
                let yc = dom.y_min + (j as f64 + 0.5) * dyc;
                let (ddx, ddy) = periodicity.delta(x, y, xc, yc);
                if ddx.hypot(ddy) < keep_off && pair_site(k, xc, yc) {
                    return false;
                }
            }
        }
        true
    };
    let mut pairs = 0u32;
    for level in 0..=regions.buffers.len() {
        let (d, nx, ny, dx, dy) = lattice_of(level);
        for j in 0..ny {
            let y = dom.y_min + (j as f64 + 0.5) * dy;
            for i in 0..nx {
                let x = dom.x_min + (i as f64 + 0.5) * dx;
                if inside_cylinder(x, y) {
                    continue;
                }
                let p = site(Kind::Fluid, x, y, level, d, rho0 * dx * dy);
                // Depth into the buffer whose fine side this level is.
                let fine_side = regions.buffers.get(level).map(|b| (b, b.eps(x, y)));
                match regions.zone(x, y) {
                    Zone::Level(k) if k == level => {
                        let near_pairs =
                            fine_side.is_some_and(|(b, e)| e < b.width + b.coarse_diameter);
                        if !near_pairs || clear_of_pairs(level, x, y, d) {
                            ps.push(p);
                        }
                    }
                    Zone::Buffer { k, eps } if k == level => {
                        let b = &regions.buffers[k];
                        if eps > b.width - b.coarse_diameter && clear_of_pairs(level, x, y, d) {
                            ps.push(p); // a free fine particle, paired by the first step
                        }
                    }
                    Zone::Buffer { k, eps } if k + 1 == level && pair_site(k, x, y) => {
                        pairs += 1;
                        let b = &regions.buffers[k];
                        for m in split(&p, b, k as u8, eps, pairs, h_factor, periodicity) {
                            ps.push(m);
                        }
                    }
                    _ => {}
                }
            }
        }
    }
    let outer = regions.buffers.len();
    let (d, _, ny, dx, dy) = lattice_of(outer);
    let h = h_factor * d;
    let n_strip = layers_for_support(h, dx.min(dy));
    let strip_depth = n_strip as f64 * dx;
    let n_wall = layers_for_support(h, dy).max(3);
    let mass = rho0 * dx * dy;
    let lattice = |kind, x, y| site(kind, x, y, outer, d, mass);
    // Inflow and outflow strips continue the lattice beyond the x ends; staggered inflow rows
    // keep their offsets, since each particle that enters is replaced one depth behind it.
    let staggered = scene.inflow.as_ref().is_some_and(|f| f.staggered_rows);
    let (x_lo, x_hi) = if dom.x_boundary == XBoundary::InflowOutflow {
        for k in 0..n_strip {
            for j in 0..ny {
                let y = dom.y_min + (j as f64 + 0.5) * dy;
                let offset = if staggered { row_offset(j) * dx } else { 0.0 };
                let x_in = dom.x_min - (k as f64 + 0.5) * dx + offset;
                ps.push(lattice(Kind::Inlet, x_in, y));
                ps.push(lattice(Kind::Outlet, dom.x_max + (k as f64 + 0.5) * dx, y));
            }
        }
        (dom.x_min - strip_depth, dom.x_max + strip_depth)
    } else {
        (dom.x_min, dom.x_max)
    };
    // Channel walls: layers below y_min and above y_max over the whole x range.
    let (y_lo, y_hi) = if dom.y_boundary == YBoundary::Walls {
        let columns = ((x_hi - x_lo) / dx).round() as usize;
        for k in 0..n_wall {
            for i in 0..columns {
                let x = x_lo + (i as f64 + 0.5) * dx;
                ps.push(lattice(Kind::Wall, x, dom.y_min - (k as f64 + 0.5) * dy));
                ps.push(lattice(Kind::Wall, x, dom.y_max + (k as f64 + 0.5) * dy));
            }
        }
        let depth = n_wall as f64 * dy;
        (dom.y_min - depth, dom.y_max + depth)
    } else {
        (dom.y_min, dom.y_max)
    };
    // Cylinder: concentric rings of wall particles at R − (k + ½) d, each particle carrying the
    // mass of its ring segment.
    if let Some(c) = &scene.cylinder {
        let d = scene.particles.spacing;
        let lattice = |kind, x, y| site(kind, x, y, 0, d, rho0 * d * d);
        let radius = 0.5 * c.diameter;
        for k in 0..c.wall_layers {
            let r = radius - (k as f64 + 0.5) * d;
            if r <= 0.25 * d {
                let p = Particle {
                    mass: rho0 * PI * (r.max(0.0) + 0.5 * d).powi(2),
                    ..lattice(Kind::Wall, c.center[0], c.center[1])
                };
                ps.push(p);
                break;
            }
            let n = ((2.0 * PI * r / d).round() as usize).max(3);
            let seg = 2.0 * PI * r / n as f64;
            for m in 0..n {
                let a = 2.0 * PI * (m as f64 + 0.5 * (k % 2) as f64) / n as f64;
                let p = Particle {
                    mass: rho0 * seg * d,
                    ..lattice(
                        Kind::Wall,
                        c.center[0] + r * a.cos(),
                        c.center[1] + r * a.sin(),
                    )
                };
                ps.push(p);
            }
        }
    }
    let layout = Layout {
        dx,
        dy,
        strip_depth,
        bounds: GridBounds {
            x_min: x_lo,
            x_max: x_hi,
            y_min: y_lo,
            y_max: y_hi,
        },
        periodicity,
    };
    (ps, layout, pairs)
}

/// Offset of inflow row j in lattice spacings, in [−½, ½): the golden-ratio sequence, whose
/// neighbouring rows are far apart and whose offsets cover the interval evenly for any row count.
fn row_offset(j: usize) -> f64 {
    let golden = 0.5 * (5f64.sqrt() - 1.0);
    (j as f64 * golden).fract() - 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_single_has_the_papers_particle_count() {
        let scene = Scene::load("seed-single").unwrap();
        let (ps, layout, _) = build_initial_particles(&scene);
        let fluid = ps.count(Kind::Fluid);
        // The paper: 29,700 fine particles; ±5 %.
        assert!((fluid as f64 - 29_700.0).abs() < 0.05 * 29_700.0, "{fluid}");
        assert!(layout.strip_depth >= 2.0 * scene.smoothing_length());
        // Three rings of wall particles (28 + 22 + 16 at d = 0.1).
        assert_eq!(ps.count(Kind::Wall), 66);
        assert_eq!(ps.count(Kind::Inlet), ps.count(Kind::Outlet));
    }

    /// Staggered inflow rows: the same particles as the plain strip, each row shifted by its
    /// own offset within ±½ spacing (all rows different, spread over the interval), every one
    /// inside the strip and at least half a spacing from the fluid.
    #[test]
    fn staggered_inflow_rows_keep_the_strip_and_spread_their_offsets() {
        let small = |staggered: bool| {
            Scene::load("re100-compact")
                .unwrap()
                .with_overrides(&[
                    "domain.x_min=-2.0".into(),
                    "domain.x_max=3.0".into(),
                    "domain.y_min=-1.5".into(),
                    "domain.y_max=1.5".into(),
                    "probes=[{x=1.0, y=0.0}]".into(),
                    format!("inflow.staggered_rows={staggered}"),
                ])
                .unwrap()
        };
        let (plain, _, _) = build_initial_particles(&small(false));
        let scene = small(true);
        let (ps, layout, _) = build_initial_particles(&scene);
        let inlet: Vec<usize> = (0..ps.len())
            .filter(|&i| ps.kind[i] == Kind::Inlet)
            .collect();
        assert_eq!(inlet.len(), plain.count(Kind::Inlet));
        assert_eq!(ps.count(Kind::Fluid), plain.count(Kind::Fluid));
        let (x_min, dx) = (scene.domain.x_min, layout.dx);
        let mut offsets: Vec<(i64, f64)> = Vec::new();
        for &i in &inlet {
            assert!(ps.x[i] >= x_min - layout.strip_depth - 1e-12 && ps.x[i] < x_min);
            // Offset from the plain lattice's site x_min − (k + ½) dx.
            let k = ((x_min - ps.x[i]) / dx - 0.5).round();
            let offset = (ps.x[i] - (x_min - (k + 0.5) * dx)) / dx;
            assert!((-0.5..0.5).contains(&offset), "{offset}");
            let row = (ps.y[i] / layout.dy).floor() as i64;
            match offsets.iter().find(|(r, _)| *r == row) {
                Some(&(_, o)) => assert!((o - offset).abs() < 1e-9, "row {row}: {o} {offset}"),
                None => offsets.push((row, offset)),
            }
            for j in (0..ps.len()).filter(|&j| ps.kind[j] == Kind::Fluid) {
                let r = (ps.x[i] - ps.x[j]).hypot(ps.y[i] - ps.y[j]);
                assert!(r >= 0.5 * dx - 1e-12, "inlet {i} is {r} from fluid {j}");
            }
        }
        let mut sorted: Vec<f64> = offsets.iter().map(|&(_, o)| o).collect();
        sorted.sort_by(f64::total_cmp);
        let rows = sorted.len() as f64;
        let widest_gap = sorted
            .windows(2)
            .map(|w| w[1] - w[0])
            .chain([sorted[0] + 1.0 - sorted[sorted.len() - 1]])
            .fold(0.0, f64::max);
        assert!(sorted.windows(2).all(|w| w[1] - w[0] > 1e-6), "{sorted:?}");
        assert!(widest_gap < 3.0 / rows, "{widest_gap} for {rows} rows");
    }

    #[test]
    fn channel_walls_cover_one_support() {
        let scene = Scene::load("poiseuille").unwrap();
        let (ps, layout, _) = build_initial_particles(&scene);
        assert_eq!(ps.count(Kind::Fluid), 400);
        assert!(layout.bounds.y_min <= -2.0 * scene.smoothing_length());
        assert_eq!(ps.count(Kind::Inlet), 0);
    }
}
