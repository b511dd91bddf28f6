//! PNG picture of the vorticity field, read like the seed's Fig. 3: a diverging colour map
//! (blue clockwise, red counter-clockwise), the cylinder in grey, axes in cylinder diameters.
//! The field is the Shepard interpolation of the particles' vorticity on the pixel grid.

use crate::geometry::NeighbourSearch;
use crate::kernel::WendlandC2;
use crate::multiresolution::{BufferZone, RoundedRect};
use crate::particles::Kind;
use crate::solver::Simulation;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::io;
use std::path::Path;

/// Pixels per unit length of the plot (capped so that large domains stay readable files).
fn pixels_per_unit(width: f64, height: f64) -> f64 {
    (1400.0 / width).min(700.0 / height).clamp(10.0, 400.0)
}

/// Blue–white–red colour for s ∈ [−1, 1].
fn diverging(s: f64) -> RGBColor {
    let s = s.clamp(-1.0, 1.0);
    let (r, g, b) = if s < 0.0 {
        let t = -s;
        (1.0 - 0.85 * t, 1.0 - 0.7 * t, 1.0 - 0.25 * t)
    } else {
        (1.0 - 0.25 * s, 1.0 - 0.8 * s, 1.0 - 0.85 * s)
    };
    RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

/// Pixels between the dots of a buffer's outline where outlines run far apart (the seed's
/// Fig. 3(b)). Dots are 3 pixels wide where they come at least 6 pixels apart, single pixels
/// where closer.
const WIDE_DOT_PITCH: f64 = 8.0;

/// Each buffer's two sides, coarse (its outline) and fine.
fn buffer_outlines(buffers: &[BufferZone]) -> Vec<RoundedRect> {
    buffers
        .iter()
        .flat_map(|b| [b.outline, b.fine_side()])
        .collect()
}

/// Pixels between dots along the outlines. Where two outlines run closer than twice the wide
/// pitch (narrow buffers, nested tightly, in a large domain's picture), dots that far apart
/// fill the band between them like a lattice and no line can be read: the dots then come at
/// half the smallest gap, down to 3 pixels, and are single pixels.
fn dot_pitch(outlines: &[RoundedRect], pixels_per_unit: f64) -> f64 {
    let mut gap = f64::INFINITY;
    for (i, a) in outlines.iter().enumerate() {
        for b in &outlines[i + 1..] {
            for d in [
                a.x_min - b.x_min,
                a.x_max - b.x_max,
                a.y_min - b.y_min,
                a.y_max - b.y_max,
            ] {
                let px = d.abs() * pixels_per_unit;
                // Outlines that coincide (a buffer's fine side on the next one's outline) are
                // one line.
                if px >= 1.0 {
                    gap = gap.min(px);
                }
            }
        }
    }
    (0.5 * gap).clamp(3.0, WIDE_DOT_PITCH)
}

/// Interpolated vorticity at points, from the cell grid of the particles.
struct Field<'a> {
    sim: &'a Simulation,
    grid: NeighbourSearch,
}

impl<'a> Field<'a> {
    fn new(sim: &'a Simulation) -> Self {
        let ps = sim.particles();
        let mut grid = NeighbourSearch::default();
        let cell = 2.0 * sim.parameters().h_max;
        grid.build_cells(&ps.x, &ps.y, cell, sim.layout().bounds, sim.periodicity());
        Field { sim, grid }
    }

    fn vorticity(&self, x: f64, y: f64) -> Option<f64> {
        let ps = self.sim.particles();
        let per = self.sim.periodicity();
        let (mut sw, mut so) = (0.0, 0.0);
        self.grid.for_each_candidate(x, y, |j| {
            if ps.kind[j] != Kind::Fluid {
                return;
            }
            let (dx, dy) = per.delta(x, y, ps.x[j], ps.y[j]);
            let r = (dx * dx + dy * dy).sqrt();
            let w = WendlandC2::w(r, ps.h[j]) * ps.mass[j] / ps.rho[j];
            sw += w;
            so += w * ps.vorticity[j];
        });
        (sw > 1e-3 * sw.max(1.0)).then(|| so / sw)
    }
}

/// Draw the vorticity field of `sim` now into a PNG at `path`.
pub fn vorticity_png(sim: &Simulation, path: &Path) -> io::Result<()> {
    draw(sim, path).map_err(|e| io::Error::other(format!("picture {}: {e}", path.display())))
}

fn draw(sim: &Simulation, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let scene = sim.scene();
    let dom = &scene.domain;
    let ppu = pixels_per_unit(dom.width(), dom.height());
    let (plot_w, plot_h) = ((dom.width() * ppu) as u32, (dom.height() * ppu) as u32);
    let (w, h) = (plot_w + 150, plot_h + 90);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE)?;
    let (main, bar) = root.split_horizontally(w - 90);
    let range = scene.output.vorticity_range;
    let mut chart = ChartBuilder::on(&main)
        .caption(
            format!(
                "vorticity — {} (Re = {}), t = {:.2}",
                scene.name,
                scene.fluid.re,
                sim.time()
            ),
            ("sans-serif", 18),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(dom.x_min..dom.x_max, dom.y_min..dom.y_max)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x / D")
        .y_desc("y / D")
        .draw()?;
    let field = Field::new(sim);
    let area = chart.plotting_area();
    let (xr, yr) = area.get_pixel_range();
    let (npx, npy) = ((xr.end - xr.start) as usize, (yr.end - yr.start) as usize);
    let rows: Vec<Vec<RGBColor>> = {
        use rayon::prelude::*;
        (0..npy)
            .into_par_iter()
            .map(|py| {
                let y = dom.y_max - (py as f64 + 0.5) / npy as f64 * dom.height();
                (0..npx)
                    .map(|px| {
                        let x = dom.x_min + (px as f64 + 0.5) / npx as f64 * dom.width();
                        match field.vorticity(x, y) {
                            Some(om) => diverging(om / range),
                            None => RGBColor(200, 200, 200),
                        }
                    })
                    .collect()
            })
            .collect()
    };
    for (py, row) in rows.iter().enumerate() {
        let y = dom.y_max - (py as f64 + 0.5) / npy as f64 * dom.height();
        for (px, c) in row.iter().enumerate() {
            let x = dom.x_min + (px as f64 + 0.5) / npx as f64 * dom.width();
            area.draw_pixel((x, y), c)?;
        }
    }
    if let Some(c) = &scene.cylinder {
        let r_px = (0.5 * c.diameter * ppu).round() as i32;
        area.draw(&Circle::new(
            (c.center[0], c.center[1]),
            r_px,
            ShapeStyle::from(&RGBColor(90, 90, 90)).filled(),
        ))?;
    }
    // Buffers, dotted like the seed's Fig. 3(b): the outer outline and the fine side.
    let outlines = buffer_outlines(&sim.regions().buffers);
    let pitch = dot_pitch(&outlines, ppu);
    for rect in &outlines {
        let perimeter = 2.0 * (rect.x_max - rect.x_min + rect.y_max - rect.y_min);
        for [x, y] in rect.outline((perimeter * ppu / pitch) as usize) {
            if pitch >= 6.0 {
                area.draw(&Circle::new((x, y), 1, ShapeStyle::from(&BLACK).filled()))?;
            } else {
                area.draw_pixel((x, y), &BLACK)?;
            }
        }
    }
    // Colour bar, its symbol in the margin above it.
    let bar_column = bar;
    let bar = bar_column.margin(40, 40, 10, 40);
    let (bw, bh) = bar.dim_in_pixel();
    for k in 0..bh {
        let s = 1.0 - 2.0 * k as f64 / (bh.max(2) - 1) as f64;
        bar.draw(&Rectangle::new(
            [(0, k as i32), (bw as i32 / 3, k as i32 + 1)],
            diverging(s).filled(),
        ))?;
    }
    let style = ("sans-serif", 13).into_font();
    for (s, label) in [
        (1.0, format!("+{range}")),
        (0.0, "0".into()),
        (-1.0, format!("−{range}")),
    ] {
        let k = ((1.0 - s) / 2.0 * (bh as f64 - 1.0)) as i32;
        bar.draw(&Text::new(label, (bw as i32 / 3 + 4, k - 6), style.clone()))?;
    }
    bar_column.draw(&Text::new("ω", (10, 16), ("sans-serif", 16).into_font()))?;
    root.present()?;
    Ok(())
}

/// PNG plot of Cd and Cl against time (two panels), from a run's series.
pub fn force_history_png(series: &crate::run::Series, title: &str, path: &Path) -> io::Result<()> {
    draw_forces(series, title, path)
        .map_err(|e| io::Error::other(format!("plot {}: {e}", path.display())))
}

fn draw_forces(
    s: &crate::run::Series,
    title: &str,
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    if s.t.len() < 2 {
        return Ok(());
    }
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 18))?;
    let (top, bottom) = root.split_vertically(280);
    let t0 = s.t[0];
    let t1 = *s.t.last().expect("non-empty");
    for (area, values, label, color) in [
        (&top, &s.cd, "Cd", RGBColor(40, 80, 160)),
        (&bottom, &s.cl, "Cl", RGBColor(180, 50, 40)),
    ] {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let (mut lo, mut hi) = finite
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        if lo >= hi || !lo.is_finite() || !hi.is_finite() {
            (lo, hi) = (lo.min(0.0), hi.max(0.0));
        }
        if lo >= hi {
            lo -= 1.0;
            hi += 1.0;
        }
        let pad = 0.05 * (hi - lo);
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))?;
        chart
            .configure_mesh()
            .x_desc("t U / D")
            .y_desc(label)
            .draw()?;
        chart.draw_series(LineSeries::new(
            s.t.iter()
                .zip(values.iter())
                .filter(|(_, v)| v.is_finite())
                .map(|(&t, &v)| (t, v)),
            &color,
        ))?;
    }
    root.present()?;
    Ok(())
}

/// Log–log plot of the study's errors against wall time: one panel per Re and quantity (St,
/// mean Cd, Cl amplitude; errors against the published values), one curve per method.
pub fn error_vs_time_png(rows: &[crate::study::error_vs_time::Row], path: &Path) -> io::Result<()> {
    draw_error_vs_time(rows, path)
        .map_err(|e| io::Error::other(format!("plot {}: {e}", path.display())))
}

fn draw_error_vs_time(
    rows: &[crate::study::error_vs_time::Row],
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut res: Vec<f64> = Vec::new();
    for r in rows {
        if !res.contains(&r.re) {
            res.push(r.re);
        }
    }
    let panels_y = res.len().max(1);
    let root = BitMapBackend::new(path, (1200, 380 * panels_y as u32 + 40)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        "error against wall time (relative to published values; log-log)",
        ("sans-serif", 18),
    )?;
    let panels = root.split_evenly((panels_y, 3));
    let floor = 1e-4;
    let ok: Vec<_> = rows
        .iter()
        .filter(|r| r.status == "ok" && r.wall_seconds.is_some_and(|w| w > 0.0))
        .collect();
    let (w_lo, w_hi) = ok
        .iter()
        .filter_map(|r| r.wall_seconds)
        .fold((f64::MAX, f64::MIN), |(a, b), w| (a.min(w), b.max(w)));
    let (w_lo, w_hi) = if w_lo < w_hi {
        (w_lo / 1.5, w_hi * 1.5)
    } else {
        (0.1, 10.0)
    };
    let names = ["St", "mean Cd", "Cl amplitude"];
    for (i, re) in res.iter().enumerate() {
        for q in 0..3 {
            let area = &panels[i * 3 + q];
            let errs: Vec<f64> = ok
                .iter()
                .filter(|r| r.re == *re)
                .filter_map(|r| r.err[q])
                .map(|e| e.max(floor))
                .collect();
            let e_hi = errs.iter().copied().fold(floor * 10.0, f64::max) * 2.0;
            let e_lo = errs.iter().copied().fold(e_hi, f64::min) / 2.0;
            let mut chart = ChartBuilder::on(area)
                .caption(format!("Re = {re}: {}", names[q]), ("sans-serif", 15))
                .margin(8)
                .x_label_area_size(32)
                .y_label_area_size(58)
                // Log axes drawn as linear axes of log10, for labels between the decades.
                .build_cartesian_2d(w_lo.log10()..w_hi.log10(), e_lo.log10()..e_hi.log10())?;
            let sig2 = |v: &f64| {
                let x = 10f64.powf(*v);
                let digits = (1 - x.log10().floor() as i32).max(0) as usize;
                format!("{x:.digits$}")
            };
            chart
                .configure_mesh()
                .x_desc("wall seconds (points: D/d)")
                .y_desc("relative error")
                .x_labels(8)
                .y_labels(8)
                .light_line_style(RGBColor(238, 238, 238))
                .y_label_formatter(&sig2)
                .x_label_formatter(&sig2)
                .draw()?;
            if errs.is_empty() {
                // Say so rather than leave an empty frame: e.g. no run's window held three
                // shedding periods, so no Strouhal number was measured.
                let centre = (
                    0.5 * (w_lo.log10() + w_hi.log10()),
                    0.5 * (e_lo.log10() + e_hi.log10()),
                );
                let style = ("sans-serif", 14)
                    .into_font()
                    .color(&RGBColor(90, 90, 90))
                    .pos(Pos::new(HPos::Center, VPos::Center));
                chart.draw_series(std::iter::once(Text::new(
                    "not measured in these runs",
                    centre,
                    style,
                )))?;
                continue;
            }
            for (method, color) in [
                ("single", RGBColor(40, 80, 160)),
                ("multi", RGBColor(190, 50, 40)),
            ] {
                let mut pts: Vec<(f64, f64, f64)> = ok
                    .iter()
                    .filter(|r| r.re == *re && r.method == method)
                    .filter_map(|r| Some((r.wall_seconds?, r.err[q]?.max(floor), r.resolution)))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                chart
                    .draw_series(LineSeries::new(
                        pts.iter().map(|p| (p.0.log10(), p.1.log10())),
                        &color,
                    ))?
                    .label(method)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
                chart.draw_series(
                    pts.iter()
                        .map(|p| Circle::new((p.0.log10(), p.1.log10()), 4, color.filled())),
                )?;
                chart.draw_series(pts.iter().map(|p| {
                    Text::new(
                        format!("{:.0}", p.2),
                        (p.0.log10(), p.1.log10()),
                        ("sans-serif", 11).into_font().color(&color),
                    )
                }))?;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerLeft)
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::multiresolution::Regions;
    use crate::scene::Scene;

    /// The pitch of a scene's picture, and the smallest gap between two of its outlines.
    fn pitch_and_gap(scene: &Scene) -> (f64, f64) {
        let outlines = buffer_outlines(&Regions::from_scene(scene).buffers);
        let ppu = pixels_per_unit(scene.domain.width(), scene.domain.height());
        let gap = scene
            .buffers
            .iter()
            .map(|b| b.width)
            .fold(f64::MAX, f64::min)
            * ppu;
        (dot_pitch(&outlines, ppu), gap)
    }

    #[test]
    fn the_seeds_buffer_is_dotted_like_its_figure() {
        let (pitch, _) = pitch_and_gap(&Scene::load("seed").unwrap());
        assert_eq!(pitch, WIDE_DOT_PITCH);
    }

    #[test]
    fn narrow_nested_buffers_get_dots_closer_than_their_gaps() {
        // Six buffers, the narrowest 0.3 D wide in a 50 × 32 D picture: 6.6 pixels.
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/examples/scenes/re100-unconfined-wall28.toml"
        );
        let (pitch, gap) = pitch_and_gap(&Scene::load(path).unwrap());
        assert!(
            gap < 2.0 * WIDE_DOT_PITCH,
            "the case needs close lines: {gap} px"
        );
        assert!(pitch <= 0.5 * gap + 1e-9, "pitch {pitch} px, gap {gap} px");
        assert!(pitch >= 3.0);
    }
}
