//! The multi-resolution buffer (the seed's §2.2): split and merge on flows with known answers.

mod common;

use common::{assert_mass_books, on_threads, small_cylinder};
use karman::particles::Kind;
use karman::{Scene, Simulation};
use std::f64::consts::PI;

/// A uniform stream (Re = 100, no cylinder) through a buffer: coarse particles enter it on the
/// upstream side and split, fine particles leave it downstream and merge. 8 × 4 D, d_s = 0.1.
fn stream_through_buffer(extra: &str) -> Scene {
    stream(&format!("{BUFFER}\n{extra}"))
}

const BUFFER: &str = r#"
[[buffers]]
x_min = -1.8
x_max = 2.5
y_min = -1.5
y_max = 1.5
width = 0.6
corner_radius = 0.5
"#;

fn stream(extra: &str) -> Scene {
    stream_of_height(4.0, extra)
}

fn stream_of_height(height: f64, extra: &str) -> Scene {
    let half = 0.5 * height;
    Scene::from_toml(&format!(
        r#"
name = "buffer-stream"
[fluid]
re = 100.0
[domain]
x_min = -5.0
x_max = 4.5
y_min = -{half}
y_max = {half}
x_boundary = "inflow-outflow"
y_boundary = "periodic"
[particles]
spacing = 0.1
[inflow]
u = 1.0
[initial]
velocity = "inflow"
[time]
dt_max = 0.01
t_end = 3.0
{extra}
"#
    ))
    .unwrap()
}

/// Largest and rms |v − (1, 0)| over the fluid.
fn deviation_from_stream(sim: &Simulation) -> (f64, f64) {
    let ps = sim.particles();
    let (mut max, mut sum, mut n) = (0.0f64, 0.0, 0.0);
    for i in (0..ps.len()).filter(|&i| ps.kind[i] == Kind::Fluid) {
        let d = (ps.vx[i] - 1.0).hypot(ps.vy[i]);
        max = max.max(d);
        sum += d * d;
        n += 1.0;
    }
    (max, (sum / n).sqrt())
}

/// The stream stays uniform through the buffer while particles split and merge: every step's
/// velocity deviation and density error stay small, and mass is booked exactly. Measured
/// (t ∈ [1, 3]): max |v − U| 0.046, rms 0.012, max density error 0.039.
#[test]
fn uniform_stream_stays_uniform_through_a_buffer() {
    let scene = stream_through_buffer("");
    let mut sim = Simulation::new(&scene).unwrap();
    let (mut worst_v, mut worst_rms, mut worst_rho) = (0.0f64, 0.0f64, 0.0f64);
    while sim.time() < 3.0 - 1e-9 {
        let r = sim.step().unwrap();
        // The first second washes out the stitched initial lattices (8 % at t = 0.2).
        if sim.time() > 1.0 {
            let (max, rms) = deviation_from_stream(&sim);
            worst_v = worst_v.max(max);
            worst_rms = worst_rms.max(rms);
            worst_rho = worst_rho.max(r.relaxation.max_error);
        }
    }
    let b = &sim.totals().buffers;
    eprintln!(
        "uniform stream, t ∈ [1, 3]: max |v − U| {worst_v:.4}, rms {worst_rms:.4}, max density error {worst_rho:.4}, {b:?}"
    );
    assert!(
        b.splits > 100 && b.merges > 100 && b.released > 50 && b.paired > 50,
        "{b:?}"
    );
    assert!(worst_v < 0.06, "velocity deviation {worst_v}");
    assert!(worst_rms < 0.015, "rms velocity deviation {worst_rms}");
    assert!(worst_rho < 0.05, "density error {worst_rho}");
    assert_mass_books(&sim);
}

/// A fine particle found one coarse kernel support beyond its buffer, with no fine particle
/// near to pair with, is absorbed by its coarse neighbours in the next step: counted, the
/// particle gone, the mass books exact, the stream still uniform.
#[test]
fn a_stray_beyond_its_buffer_is_absorbed_by_its_coarse_neighbours() {
    let scene = stream_through_buffer("");
    let mut sim = Simulation::new(&scene).unwrap();
    for _ in 0..5 {
        sim.step().unwrap();
    }
    // A coarse particle 0.8 downstream of the buffer (x_max = 2.5; one coarse support is
    // 2 · 1.3 · 0.1414 = 0.37) made a fine one: a stray as a fine particle that left the
    // buffer unpaired would be, with the coarse particle's mass so the books still hold.
    let ps = sim.particles_mut();
    let i = (0..ps.len())
        .filter(|&i| ps.kind[i] == Kind::Fluid && ps.pair[i] == 0)
        .min_by(|&a, &b| {
            let r = |i: usize| (ps.x[i] - 3.3).hypot(ps.y[i]);
            r(a).total_cmp(&r(b))
        })
        .unwrap();
    assert_eq!(ps.level[i], 1);
    ps.level[i] = 0;
    ps.diameter[i] = 0.1;
    ps.h[i] = 0.13;
    let before = sim.totals().buffers;
    sim.step().unwrap();
    let after = sim.totals().buffers;
    assert_eq!(
        after.absorbed_strays - before.absorbed_strays,
        1,
        "{after:?}"
    );
    let ps = sim.particles();
    let strays_left = (0..ps.len())
        .filter(|&i| ps.kind[i] == Kind::Fluid && ps.level[i] == 0 && ps.x[i] > 2.8)
        .count();
    assert_eq!(strays_left, 0);
    // The stray's mass went to its receivers: the books (initial + in − out = now) hold.
    assert_mass_books(&sim);
    let (max, _) = deviation_from_stream(&sim);
    assert!(max < 0.1, "velocity deviation {max}");
}

/// Lamb–Oseen vortex (Γ = 1, core radius 0.3) at (−3.3, 0), carried by the stream; 1.7 D from
/// the inlet, whose uniform velocity would otherwise cut into its far field.
fn add_vortex(sim: &mut Simulation) {
    let (gamma, rc, x0) = (1.0, 0.3, -3.3);
    let ps = sim.particles_mut();
    for i in 0..ps.len() {
        if ps.kind[i] != Kind::Fluid {
            continue;
        }
        let (dx, dy) = (ps.x[i] - x0, ps.y[i]);
        let r2 = dx * dx + dy * dy;
        if r2 > 0.0 {
            let u_theta = gamma / (2.0 * PI * r2.sqrt()) * (1.0 - (-r2 / (rc * rc)).exp());
            let r = r2.sqrt();
            ps.vx[i] += -u_theta * dy / r;
            ps.vy[i] += u_theta * dx / r;
        }
    }
}

/// Circulation Σ V ω within radius R of the vortex, whose centre is found as the vorticity
/// centroid near where the stream has carried it.
fn circulation(sim: &Simulation, radius: f64) -> (f64, [f64; 2]) {
    let ps = sim.particles();
    let mut c = [-3.3 + sim.time(), 0.0];
    let mut gamma = 0.0;
    for _ in 0..3 {
        let (mut g, mut gx, mut gy) = (0.0, 0.0, 0.0);
        for i in 0..ps.len() {
            let (dx, dy) = (ps.x[i] - c[0], ps.y[i] - c[1]);
            if ps.kind[i] == Kind::Fluid && dx * dx + dy * dy < radius * radius {
                let w = ps.mass[i] / ps.rho[i] * ps.vorticity[i];
                g += w;
                if ps.vorticity[i] > 0.0 {
                    gx += w * ps.x[i];
                    gy += w * ps.y[i];
                }
            }
        }
        gamma = g;
        let wsum: f64 = (0..ps.len())
            .filter(|&i| {
                let (dx, dy) = (ps.x[i] - c[0], ps.y[i] - c[1]);
                ps.kind[i] == Kind::Fluid
                    && ps.vorticity[i] > 0.0
                    && dx * dx + dy * dy < radius * radius
            })
            .map(|i| ps.mass[i] / ps.rho[i] * ps.vorticity[i])
            .sum();
        if wsum > 0.0 {
            c = [gx / wsum, gy / wsum];
        }
    }
    (gamma, c)
}

/// Circulation of the vortex at t = 0.5, 1, …, 6.5 (it crosses the upstream buffer near t = 1.8
/// and the downstream one near t = 5.5), and the largest deviation of a pair's separation from
/// its rule, and the spin of pairs in the vortex core against half the local vorticity.
fn advect_vortex(scene: &Scene) -> (Vec<f64>, f64, Vec<(f64, f64)>) {
    let mut sim = Simulation::new(scene).unwrap();
    add_vortex(&mut sim);
    let mut gammas = Vec::new();
    let mut worst_separation = 0.0f64;
    let mut spins = Vec::new();
    let mut next = 0.5;
    while sim.time() < 6.5 - 1e-9 {
        let known = sim.totals().buffers.next_pair_id;
        sim.step().unwrap();
        let ps = sim.particles();
        let regions = sim.regions();
        let (gamma, c) = circulation(&sim, 0.9);
        for [a, b] in karman::multiresolution::split_merge::pair_members(ps).0 {
            let (a, b) = (a as usize, b as usize);
            if ps.pair[a] >= known {
                continue; // formed in this step: shaped by the next step's rigid motion
            }
            let zone = &regions.buffers[ps.level[a] as usize];
            let (cx, cy) = (0.5 * (ps.x[a] + ps.x[b]), 0.5 * (ps.y[a] + ps.y[b]));
            let rule = ps.pair_span[a] * (zone.eps(cx, cy) / zone.width).clamp(0.0, 1.0);
            let s = (ps.x[b] - ps.x[a]).hypot(ps.y[b] - ps.y[a]);
            worst_separation = worst_separation.max((s - rule).abs() / zone.fine_diameter);
            if (cx - c[0]).hypot(cy - c[1]) < 0.2 {
                spins.push((ps.spin[a], 0.25 * (ps.vorticity[a] + ps.vorticity[b])));
            }
        }
        if sim.time() >= next - 1e-9 {
            gammas.push(gamma);
            next += 0.5;
        }
    }
    (gammas, worst_separation, spins)
}

/// A vortex advected through the buffer twice (coarse → fine → coarse) keeps its circulation
/// within 3 % of the same vortex on fine particles everywhere; the pairs keep the separation
/// their rule prescribes and rotate with the vortex (spin within 25 % of ω/2 on average).
/// Measured: circulation within 1.3 %, separation within 0.005 d_s, spin 11 % above ω/2.
#[test]
fn vortex_keeps_its_circulation_through_the_buffer_and_pairs_turn_with_it() {
    let fine = stream("")
        .with_overrides(&["fluid.re=1000".into()])
        .unwrap();
    let multi = stream_through_buffer("")
        .with_overrides(&["fluid.re=1000".into()])
        .unwrap();
    let (g_fine, _, _) = advect_vortex(&fine);
    let (g_multi, separation, spins) = advect_vortex(&multi);
    eprintln!("circulation, fine only: {g_fine:.4?}");
    eprintln!("circulation, with buffer: {g_multi:.4?}");
    let worst = g_fine
        .iter()
        .zip(&g_multi)
        .map(|(f, m)| (m / f - 1.0).abs())
        .fold(0.0, f64::max);
    let (spin, half_vorticity) = spins
        .iter()
        .fold((0.0, 0.0), |(a, b), &(s, w)| (a + s, b + w));
    eprintln!(
        "worst circulation ratio error {worst:.4}; separation off its rule by ≤ {separation:.2e} d_s; \
         pairs in the core: {} samples, mean spin {:.3} vs ω/2 {:.3}",
        spins.len(),
        spin / spins.len().max(1) as f64,
        half_vorticity / spins.len().max(1) as f64
    );
    assert!(worst < 0.03, "circulation differs by {worst}");
    assert!(
        separation < 0.02,
        "separation off its rule by {separation} d_s"
    );
    assert!(spins.len() > 20, "too few pairs in the core");
    assert!(
        (spin / half_vorticity - 1.0).abs() < 0.25,
        "spin {spin} vs ω/2 {half_vorticity}"
    );
}

/// A built-in scene's simulation at its start, its fluid particles within 5 % of `expected`.
fn start_with_count(name: &str, expected: f64) -> Simulation {
    let sim = Simulation::new(&Scene::load(name).unwrap()).unwrap();
    let n = sim.fluid_count() as f64;
    assert!(
        (n - expected).abs() < 0.05 * expected,
        "{name}: {n} particles"
    );
    sim
}

/// `steps` steps, each with a density error below 0.3, and the mass books closed after them.
fn assert_steps_stably(sim: &mut Simulation, steps: usize) {
    let mut worst = 0.0f64;
    for _ in 0..steps {
        worst = worst.max(sim.step().unwrap().relaxation.max_error);
    }
    let (name, n) = (&sim.scene().name, sim.fluid_count());
    eprintln!("{name}: {n} particles, worst density error {worst:.3} in {steps} steps");
    assert!(worst < 0.3, "density error {worst}");
    assert_mass_books(sim);
}

/// The seed's multi-resolution scene: the paper's particle count, and a stable start.
#[test]
fn seed_scene_starts_and_steps_stably() {
    let mut sim = start_with_count("seed", 17_800.0);
    assert_steps_stably(&mut sim, 20);
}

/// The four-level scene: particles of each of its four diameters, the finest at the
/// cylinder and the coarsest at the inflow, and a stable start through three nested buffers.
#[test]
fn seed_4_levels_scene_has_four_levels_and_steps_stably() {
    // 37,834 on average over the documented run (docs/error-vs-runtime.md).
    let mut sim = start_with_count("seed-4-levels", 37_800.0);
    let ps = sim.particles();
    let fluid = |i: &usize| ps.kind[*i] == Kind::Fluid;
    for level in 0..4u8 {
        let d = 0.05 * 2f64.sqrt().powi(level as i32);
        let free = (0..ps.len())
            .filter(fluid)
            .filter(|&i| ps.level[i] == level && ps.pair[i] == 0)
            .collect::<Vec<_>>();
        assert!(
            free.len() > 500,
            "level {level}: {} free particles",
            free.len()
        );
        assert!(
            free.iter()
                .all(|&i| (ps.diameter[i] / d - 1.0).abs() < 1e-9),
            "level {level} is not of diameter {d}"
        );
    }
    let nearest = |x: f64, y: f64| {
        (0..ps.len()).filter(fluid).min_by(|&a, &b| {
            let r = |i: usize| (ps.x[i] - x).hypot(ps.y[i] - y);
            r(a).total_cmp(&r(b))
        })
    };
    assert_eq!(ps.level[nearest(0.0, 0.6).unwrap()], 0);
    assert_eq!(ps.level[nearest(-9.0, 0.0).unwrap()], 3);
    assert_steps_stably(&mut sim, 10);
}

/// Re = 100 in the 50 × 32 D domain: about 33,300 particles for what fine ones alone would fill
/// with 160,000, the finest at the cylinder and the coarsest in the far field, upstream and
/// beside the wake, and a stable start through the three buffers.
#[test]
fn re100_unconfined_scene_is_coarse_far_away_and_steps_stably() {
    let mut sim = start_with_count("re100-unconfined", 33_300.0);
    let ps = sim.particles();
    let level_at = |x: f64, y: f64| {
        let i = (0..ps.len())
            .filter(|&i| ps.kind[i] == Kind::Fluid)
            .min_by(|&a, &b| {
                let r = |i: usize| (ps.x[i] - x).hypot(ps.y[i] - y);
                r(a).total_cmp(&r(b))
            })
            .unwrap();
        ps.level[i]
    };
    assert_eq!(level_at(0.0, 0.6), 0);
    assert_eq!(level_at(10.0, 0.0), 1);
    assert_eq!(level_at(15.0, 6.0), 2);
    assert_eq!(level_at(-15.0, 0.0), 3);
    assert_eq!(level_at(25.0, 12.0), 3);
    assert_steps_stably(&mut sim, 10);
}

/// A scene file of `examples/scenes`.
fn example_scene(file: &str) -> Scene {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes");
    Scene::from_file(&dir.join(file)).unwrap()
}

/// `seed-4-levels-wide.toml` (docs/error-vs-runtime.md, "A wider finest region") is
/// `seed-4-levels` with its three buffers moved out and nothing else changed: its finest region
/// holds the built-in scene's, so the pair compares the layouts alone.
#[test]
fn the_wide_four_level_scene_moves_only_the_buffers() {
    let wide = example_scene("seed-4-levels-wide.toml");
    let base = Scene::load("seed-4-levels").unwrap();
    assert_eq!(wide.name, "seed-4-levels-wide");
    assert_eq!(wide.buffers.len(), base.buffers.len());
    for (w, b) in wide.buffers.iter().zip(&base.buffers) {
        assert!(w.x_min < b.x_min && w.x_max > b.x_max, "{w:?} around {b:?}");
        assert!(w.y_min < b.y_min && w.y_max > b.y_max, "{w:?} around {b:?}");
        assert_eq!((w.width, w.corner_radius), (b.width, b.corner_radius));
    }
    let mut same = wide.clone();
    same.name = base.name.clone();
    same.buffers = base.buffers.clone();
    assert_eq!(same, base, "differs from seed-4-levels beyond its buffers");
    let mut sim = Simulation::new(&wide).unwrap();
    assert_steps_stably(&mut sim, 5);
}

/// The near-wall refinements of `re100-unconfined` in `examples/scenes` (docs/validation.md)
/// are that scene with finer particles at the cylinder and buffers added inside its three:
/// the far field the same to the last value, so the runs differ only near the wall.
#[test]
fn near_wall_refinements_of_re100_unconfined_change_only_the_inner_levels() {
    let base = Scene::load("re100-unconfined").unwrap();
    for (file, spacing, added) in [
        ("re100-unconfined-wall14.toml", 0.0707107, 1),
        ("re100-unconfined-wall20.toml", 0.05, 2),
    ] {
        let scene = example_scene(file);
        assert_eq!(scene.particles.spacing, spacing, "{file}");
        assert_eq!(scene.buffers[added..], base.buffers[..], "{file}");
        assert!(
            (scene.outer_diameter() - base.outer_diameter()).abs() < 1e-6,
            "{file}"
        );
        let mut same = scene.clone();
        same.name = base.name.clone();
        same.particles.spacing = base.particles.spacing;
        same.buffers.drain(..added);
        assert_eq!(
            same, base,
            "{file}: differs from re100-unconfined beyond its inner levels"
        );
    }
}

/// The built-in `re100`, the validation case at Re = 100 with a lift clean enough for a coupled
/// structure, is `re100-unconfined-wall20.toml` with the density correction by the positions and
/// nothing else changed: the figures measured for the pair (docs/validation.md) hold for it.
#[test]
fn the_built_in_re100_is_the_wall20_scene_with_the_position_correction() {
    let wall20 = example_scene("re100-unconfined-wall20.toml");
    let re100 = Scene::load("re100").unwrap();
    assert_eq!(re100.name, "re100");
    let with_option = wall20
        .with_overrides(&["solver.density_correction=\"positions\"".into()])
        .unwrap();
    assert_ne!(with_option.solver, wall20.solver);
    let mut same = re100.clone();
    same.name = with_option.name.clone();
    assert_eq!(same, with_option);
}

/// `re100-unconfined-wall28.toml`, 28.3 particles per diameter at the wall, moves the built-in
/// scene's first buffer out to make room for three more inside it: its two outer buffers, and
/// all else but the spacing and the buffers (K among it, since the coarse cells follow the
/// particles' size; docs/validation.md), are the built-in scene's.
#[test]
fn the_finest_near_wall_refinement_keeps_the_far_field() {
    let base = Scene::load("re100-unconfined").unwrap();
    let scene = example_scene("re100-unconfined-wall28.toml");
    assert_eq!(scene.particles.spacing, 0.0353553);
    assert_eq!(scene.buffers.len(), 6);
    assert_eq!(scene.buffers[4..], base.buffers[1..]);
    assert!((scene.outer_diameter() - base.outer_diameter()).abs() < 1e-6);
    let mut same = scene.clone();
    same.name = base.name.clone();
    same.particles.spacing = base.particles.spacing;
    same.buffers = base.buffers.clone();
    assert_eq!(
        same, base,
        "differs from re100-unconfined beyond its inner levels"
    );
}

/// The small cylinder scene with a buffer around the cylinder (≈ 2,900 particles).
fn small_cylinder_with_buffer() -> Scene {
    small_cylinder()
        .with_overrides(&[
            "inflow.ramp_time=0.2".into(),
            "buffers=[{x_min=-1.8, x_max=3.2, y_min=-1.6, y_max=1.6, width=0.5, corner_radius=0.5}]"
                .into(),
        ])
        .unwrap()
}

/// Split, merge and pairing decide in a fixed order: 1 and 2 threads give the same particles.
#[test]
fn buffer_runs_do_not_depend_on_the_thread_count() {
    let scene = small_cylinder_with_buffer();
    let run = |threads: usize| {
        on_threads(threads, || {
            let mut sim = Simulation::new(&scene).unwrap();
            for _ in 0..40 {
                sim.step().unwrap();
            }
            sim.save_state()
        })
    };
    let (one, two) = (run(1), run(2));
    assert!(one.totals.buffers.splits > 0 && one.totals.buffers.merges > 0);
    assert!(one == two, "1 and 2 threads differ");
}

/// A restored state with pairs in flight replays bitwise.
#[test]
fn restored_state_with_pairs_replays_bitwise() {
    let scene = small_cylinder_with_buffer();
    let mut sim = Simulation::new(&scene).unwrap();
    for _ in 0..30 {
        sim.step().unwrap();
    }
    let saved = sim.save_state();
    for _ in 0..20 {
        sim.step().unwrap();
    }
    let mut other = Simulation::new(&scene).unwrap();
    other.restore_state(&saved);
    for _ in 0..20 {
        other.step().unwrap();
    }
    assert!(sim.save_state() == other.save_state(), "replay differs");
}

/// Three levels (d_s, √2 d_s, 2 d_s) as nested buffers: particles split and merge across both,
/// the stream stays uniform (rms |v − U| measured 0.023 over t ∈ [1, 2] with these narrow
/// 0.5 D buffers) and the books balance.
#[test]
fn nested_buffers_make_three_levels() {
    let scene = stream_of_height(
        6.0,
        r#"
[[buffers]]
x_min = -1.8
x_max = 2.5
y_min = -1.2
y_max = 1.2
width = 0.5
corner_radius = 0.5
[[buffers]]
x_min = -3.2
x_max = 3.6
y_min = -2.2
y_max = 2.2
width = 0.5
corner_radius = 0.5
"#,
    );
    let mut sim = Simulation::new(&scene).unwrap();
    let levels = |sim: &Simulation| {
        let ps = sim.particles();
        let mut n = [0usize; 3];
        for i in (0..ps.len()).filter(|&i| ps.kind[i] == Kind::Fluid) {
            n[ps.level[i] as usize] += 1;
        }
        n
    };
    let start = levels(&sim);
    let mut worst_rms = 0.0f64;
    while sim.time() < 2.0 - 1e-9 {
        sim.step().unwrap();
        if sim.time() > 1.0 {
            worst_rms = worst_rms.max(deviation_from_stream(&sim).1);
        }
    }
    let end = levels(&sim);
    let b = sim.totals().buffers;
    eprintln!(
        "three levels: particles per level {start:?} → {end:?}, rms |v − U| {worst_rms:.4}, {b:?}"
    );
    assert!(start.iter().all(|&n| n > 100), "{start:?}");
    assert!(b.splits > 200 && b.merges > 200, "{b:?}");
    assert!(worst_rms < 0.03, "rms velocity deviation {worst_rms}");
    assert_mass_books(&sim);
}
