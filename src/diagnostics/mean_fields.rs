//! Time-averaged fields on a grid of square cells (`output.mean_fields`): every step of the
//! analysis window adds each fluid particle's velocity, pressure, |u|² and vorticity to the cell
//! it is in. A mean over steps is what the flow's mean pressure needs: the pressure carries an
//! oscillation at f ≈ 1–10 U/D (the density relaxation's spring, `docs/validation.md`) that a
//! handful of VTK frames samples rather than averages — ±0.4 at x = 0 in the steady box, against
//! a mean pressure difference of 0.1 along the stream.
//!
//! Each cell also keeps Σt, Σt² and Σt·u, so the least-squares slope ∂u/∂t of its samples comes
//! out with the means: the unsteady term of Bernoulli's equation (`examples/python/outer_stream.py`).
//!
//! [`MeanSurfacePressure`] does the same for the pressure on the cylinder's outer wall ring, the
//! pressure the force integral uses, as Cp against a reference upstream.

use super::on_outer_ring;
use crate::output::write_atomically;
use crate::particles::{Kind, Particles};
use crate::scene::Cylinder;
use crate::solver::hydrostatic::HydrostaticPressure;
use std::io;
use std::path::Path;

/// Sums per cell: samples, u, v, p, |u|², ω, t, t², t·u.
const SUMS: usize = 9;

#[derive(Debug, Clone)]
pub struct MeanFields {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    sums: Vec<[f64; SUMS]>,
    steps: u64,
    t_first: f64,
    t_last: f64,
}

impl MeanFields {
    /// A grid of cells `cell` wide over [x_min, x_max] × [y_min, y_max] (the last row and column
    /// may reach past the domain).
    pub fn new(bounds: [f64; 4], cell: f64) -> MeanFields {
        let [x_min, x_max, y_min, y_max] = bounds;
        let nx = (((x_max - x_min) / cell).ceil() as usize).max(1);
        let ny = (((y_max - y_min) / cell).ceil() as usize).max(1);
        MeanFields {
            x0: x_min,
            y0: y_min,
            cell,
            nx,
            ny,
            sums: vec![[0.0; SUMS]; nx * ny],
            steps: 0,
            t_first: f64::NAN,
            t_last: f64::NAN,
        }
    }

    /// Steps added so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Times of the first and the last step added.
    pub fn window(&self) -> (f64, f64) {
        (self.t_first, self.t_last)
    }

    /// Add the fluid particles at time t; `hydrostatic` is the pressure's part that balances a
    /// streamwise body force (as in the VTK frames' `pressure`).
    pub fn add(&mut self, ps: &Particles, hydrostatic: HydrostaticPressure, t: f64) {
        for i in 0..ps.len() {
            if ps.kind[i] != Kind::Fluid {
                continue;
            }
            let cx = ((ps.x[i] - self.x0) / self.cell).floor();
            let cy = ((ps.y[i] - self.y0) / self.cell).floor();
            if !(cx >= 0.0 && cy >= 0.0 && (cx as usize) < self.nx && (cy as usize) < self.ny) {
                continue;
            }
            let (u, v) = (ps.vx[i], ps.vy[i]);
            let p = ps.p[i] + hydrostatic.at(ps.x[i]);
            let s = &mut self.sums[cy as usize * self.nx + cx as usize];
            let sample = [
                1.0,
                u,
                v,
                p,
                u * u + v * v,
                ps.vorticity[i],
                t,
                t * t,
                t * u,
            ];
            for (a, b) in s.iter_mut().zip(sample) {
                *a += b;
            }
        }
        if self.steps == 0 {
            self.t_first = t;
        }
        self.t_last = t;
        self.steps += 1;
    }

    /// The means of one cell (row-major, x fastest): samples, u, v, p, B = p/ρ0 + ⟨|u|²⟩/2,
    /// ω and the slope ∂u/∂t; `None` for a cell no particle visited.
    pub fn cell_means(&self, k: usize, rho0: f64) -> Option<[f64; 7]> {
        let s = &self.sums[k];
        let n = s[0];
        if n == 0.0 {
            return None;
        }
        let mean = |c: usize| s[c] / n;
        // Least squares of u against t over the cell's samples; 0 when they share one time.
        let var_t = mean(7) - mean(6) * mean(6);
        let slope = if var_t > 1e-12 * mean(7).max(1e-300) {
            (mean(8) - mean(6) * mean(1)) / var_t
        } else {
            0.0
        };
        Some([
            n,
            mean(1),
            mean(2),
            mean(3),
            mean(3) / rho0 + 0.5 * mean(4),
            mean(5),
            slope,
        ])
    }

    /// Centre of cell k.
    pub fn cell_centre(&self, k: usize) -> (f64, f64) {
        let (cx, cy) = (k % self.nx, k / self.nx);
        (
            self.x0 + (cx as f64 + 0.5) * self.cell,
            self.y0 + (cy as f64 + 0.5) * self.cell,
        )
    }

    /// Write `mean_fields.csv` (through a temporary file, so a reader never sees half of it):
    /// a comment line with the window, then `x,y,samples,u,v,p,total_pressure,vorticity,dudt`
    /// per visited cell.
    pub fn write_csv(&self, path: &Path, rho0: f64) -> io::Result<()> {
        write_atomically(path, |out| {
            writeln!(
                out,
                "# mean over {} steps, t = {:e} to {:e}, cells {:e} wide",
                self.steps, self.t_first, self.t_last, self.cell
            )?;
            writeln!(out, "x,y,samples,u,v,p,total_pressure,vorticity,dudt")?;
            for k in 0..self.sums.len() {
                if let Some(m) = self.cell_means(k, rho0) {
                    let (x, y) = self.cell_centre(k);
                    write!(out, "{x:e},{y:e},{}", m[0])?;
                    for v in &m[1..] {
                        write!(out, ",{v:e}")?;
                    }
                    writeln!(out)?;
                }
            }
            Ok(())
        })
    }
}

/// The mean pressure of each particle of the cylinder's outer wall ring (radius R − d/2, as in
/// the force integral), and of a reference slab of fluid one diameter inside the domain's
/// upstream end (|x − (x_min + D)| < d, |y − y_c| > 2 D: away from the body), over every step.
#[derive(Debug, Clone)]
pub struct MeanSurfacePressure {
    cylinder: Cylinder,
    spacing: f64,
    x_ref: f64,
    /// Angle of each ring particle from the front stagnation point, degrees in (−180, 180]
    /// (positive on the side y > y_c), sorted; found at the first step (walls do not move).
    angles: Vec<f64>,
    /// Σp per ring particle.
    sums: Vec<f64>,
    reference_sum: f64,
    reference_steps: u64,
    steps: u64,
}

impl MeanSurfacePressure {
    pub fn new(cylinder: &Cylinder, spacing: f64, x_min: f64) -> MeanSurfacePressure {
        MeanSurfacePressure {
            cylinder: cylinder.clone(),
            spacing,
            x_ref: x_min + cylinder.diameter,
            angles: Vec::new(),
            sums: Vec::new(),
            reference_sum: 0.0,
            reference_steps: 0,
            steps: 0,
        }
    }

    /// The angle of a wall particle on the force integral's ring.
    fn angle(&self, x: f64, y: f64) -> Option<f64> {
        on_outer_ring(&self.cylinder, self.spacing, x, y)
            .map(|(dx, dy, _)| dy.atan2(-dx).to_degrees())
    }

    pub fn add(&mut self, ps: &Particles, hydrostatic: HydrostaticPressure) {
        let pressure = |i: usize| ps.p[i] + hydrostatic.at(ps.x[i]);
        if self.angles.is_empty() {
            self.angles = (0..ps.len())
                .filter(|&i| ps.kind[i] == Kind::Wall)
                .filter_map(|i| self.angle(ps.x[i], ps.y[i]))
                .collect();
            self.angles.sort_by(f64::total_cmp);
            self.sums = vec![0.0; self.angles.len()];
        }
        let (mut slab, mut slab_n) = (0.0, 0usize);
        for i in 0..ps.len() {
            match ps.kind[i] {
                Kind::Wall => {
                    if let Some(a) = self.angle(ps.x[i], ps.y[i]) {
                        // The ring particle at this angle (the particles may have been reordered).
                        let k = self.angles.partition_point(|&b| b < a - 1e-9);
                        if k < self.sums.len() {
                            self.sums[k] += pressure(i);
                        }
                    }
                }
                Kind::Fluid
                    if (ps.x[i] - self.x_ref).abs() < self.spacing
                        && (ps.y[i] - self.cylinder.center[1]).abs()
                            > 2.0 * self.cylinder.diameter =>
                {
                    slab += pressure(i);
                    slab_n += 1;
                }
                _ => {}
            }
        }
        if slab_n > 0 {
            self.reference_sum += slab / slab_n as f64;
            self.reference_steps += 1;
        }
        self.steps += 1;
    }

    /// Write `mean_surface.csv`: a comment line with the window and the reference, then
    /// `theta_deg,p,cp` per ring particle (Cp = (p − p_ref) / (½ ρ0 U²); empty when the domain
    /// has no reference slab).
    pub fn write_csv(
        &self,
        path: &Path,
        rho0: f64,
        u_ref: f64,
        window: (f64, f64),
    ) -> io::Result<()> {
        write_atomically(path, |out| {
            let reference = (self.reference_steps > 0)
                .then(|| self.reference_sum / self.reference_steps as f64);
            writeln!(
                out,
                "# mean over {} steps, t = {:e} to {:e}; p_ref = {} (fluid at |x - {:e}| < {:e}, |y - {:e}| > {:e})",
                self.steps,
                window.0,
                window.1,
                reference.map_or("none".to_string(), |r| format!("{r:e}")),
                self.x_ref,
                self.spacing,
                self.cylinder.center[1],
                2.0 * self.cylinder.diameter
            )?;
            writeln!(out, "theta_deg,p,cp")?;
            let q = 0.5 * rho0 * u_ref * u_ref;
            for (a, s) in self.angles.iter().zip(&self.sums) {
                let p = s / self.steps.max(1) as f64;
                match reference {
                    Some(r) => writeln!(out, "{a:e},{p:e},{:e}", (p - r) / q)?,
                    None => writeln!(out, "{a:e},{p:e},")?,
                }
            }
            Ok(())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::build_initial_particles;
    use crate::scene::Scene;

    /// A stream speeding up as u = 1 + a t, sampled at 11 times: every visited cell reads the
    /// mean velocity, the pressure, B and the slope a exactly (to round-off); cells outside the
    /// fluid stay out of the table.
    #[test]
    fn means_and_slope_of_a_uniformly_accelerating_stream() {
        let scene = Scene::load("taylor-green").unwrap();
        let (mut ps, _, _) = build_initial_particles(&scene);
        let mut mean = MeanFields::new([0.0, 1.0, 0.0, 1.0], 0.25);
        let a = 0.3;
        for step in 0..=10 {
            let t = 2.0 + 0.1 * step as f64;
            for i in 0..ps.len() {
                ps.vx[i] = 1.0 + a * t;
                ps.vy[i] = 0.5;
                ps.p[i] = 2.0 - t;
                ps.vorticity[i] = 0.0;
            }
            mean.add(&ps, HydrostaticPressure::default(), t);
        }
        assert_eq!(mean.steps(), 11);
        let mut visited = 0;
        for k in 0..16 {
            let m = mean
                .cell_means(k, 1.0)
                .expect("every cell of the box holds fluid");
            visited += 1;
            let (u, p) = (1.0 + a * 2.5, 2.0 - 2.5);
            // ⟨|u|²⟩ over the 11 sample times, directly.
            let u2 = (0..=10)
                .map(|s| 0.25 + (1.0 + a * (2.0 + 0.1 * s as f64)).powi(2))
                .sum::<f64>()
                / 11.0;
            assert!(
                (m[1] - u).abs() < 1e-12 && (m[2] - 0.5).abs() < 1e-12,
                "{m:?}"
            );
            assert!((m[3] - p).abs() < 1e-12, "{m:?}");
            assert!((m[4] - (p + 0.5 * u2)).abs() < 1e-9, "{m:?}");
            assert!((m[6] - a).abs() < 1e-9, "{m:?}");
        }
        assert_eq!(visited, 16);
        let dir = std::env::temp_dir().join(format!("karman-mean-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("mean_fields.csv");
        mean.write_csv(&path, 1.0).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert!(lines.next().unwrap().starts_with("# mean over 11 steps"));
        assert_eq!(
            lines.next().unwrap(),
            "x,y,samples,u,v,p,total_pressure,vorticity,dudt"
        );
        assert_eq!(lines.count(), 16);
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// A linear pressure p = 0.1 x + 2 over re100-compact's initial particles, the particles reversed
    /// between the two steps: every ring particle's mean and Cp are those of its own position,
    /// the angles run from the front (0°) over the side y > 0 (+90°) to the base (±180°).
    #[test]
    fn surface_pressure_follows_each_ring_particle() {
        let scene = Scene::load("re100-compact").unwrap();
        let (mut ps, _, _) = build_initial_particles(&scene);
        let cyl = scene.cylinder.clone().unwrap();
        let d = scene.particles.spacing;
        let mut surface = MeanSurfacePressure::new(&cyl, d, scene.domain.x_min);
        for step in 0..2 {
            if step == 1 {
                let order: Vec<u32> = (0..ps.len() as u32).rev().collect();
                ps.permute(&order);
            }
            for i in 0..ps.len() {
                ps.p[i] = 0.1 * ps.x[i] + 2.0;
            }
            surface.add(&ps, HydrostaticPressure::default());
        }
        let n = surface.angles.len();
        assert!(n > 20, "{n} ring particles");
        assert!(surface.angles[0] > -180.0 && surface.angles[n - 1] <= 180.0);
        let ring = 0.5 * cyl.diameter - 0.5 * d;
        let p_ref = 0.1 * (scene.domain.x_min + cyl.diameter) + 2.0;
        for (a, s) in surface.angles.iter().zip(&surface.sums) {
            let x = cyl.center[0] - ring * a.to_radians().cos();
            assert!((s / 2.0 - (0.1 * x + 2.0)).abs() < 1e-9, "{a}: {}", s / 2.0);
        }
        assert!((surface.reference_sum / 2.0 - p_ref).abs() < 0.1 * d);
        let dir = std::env::temp_dir().join(format!("karman-surface-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("mean_surface.csv");
        surface.write_csv(&path, 1.0, 1.0, (0.0, 0.01)).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let rows: Vec<Vec<f64>> = text
            .lines()
            .skip(2)
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), n);
        let front = rows
            .iter()
            .min_by(|a, b| a[0].abs().total_cmp(&b[0].abs()))
            .unwrap();
        assert!((front[2] - (front[1] - surface.reference_sum / 2.0) / 0.5).abs() < 1e-12);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
