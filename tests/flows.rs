//! Behaviour tests of the solver on flows with known answers (coarse, fast).

mod common;

use common::{assert_mass_books, in_free_stream, on_threads, small_cylinder};
use karman::particles::Kind;
use karman::{Scene, Simulation};

fn assert_bitwise_equal(a: &[karman::Force], b: &[karman::Force]) {
    assert_eq!(a.len(), b.len());
    for (a, b) in a.iter().zip(b) {
        assert_eq!(a.fx.to_bits(), b.fx.to_bits());
        assert_eq!(a.fy.to_bits(), b.fy.to_bits());
    }
}

fn kinetic_energy(sim: &Simulation) -> f64 {
    let ps = sim.particles();
    (0..ps.len())
        .filter(|&i| ps.kind[i] == Kind::Fluid)
        .map(|i| 0.5 * ps.mass[i] * (ps.vx[i].powi(2) + ps.vy[i].powi(2)))
        .sum()
}

/// Taylor–Green vortex (Re = 100, 50 × 50 particles): kinetic energy within 5 % of e^{2bt},
/// b = −8π²/Re, at every step up to t = 0.15 (E falls to 79 % of E0), with the default
/// gradient correction (the divergence's) and with the lattice's scalar alone. Measured
/// (2026-12-23, worst error up to t = 0.15): 3.3 % and 1.7 %; up to t = 0.3, 4.2 % and 6.3 %, as
/// the lattice squeezed into the stagnation lines degenerates (docs/validation.md). With the
/// correction on the pressure gradient too (`"kernel"`) it was 7.3 %.
#[test]
fn taylor_green_energy_decay() {
    for correction in ["divergence", "lattice"] {
        let scene = Scene::load("taylor-green")
            .unwrap()
            .with_overrides(&[format!("solver.gradient_correction=\"{correction}\"")])
            .unwrap();
        let mut sim = Simulation::new(&scene).unwrap();
        let e0 = kinetic_energy(&sim);
        let b = -8.0 * std::f64::consts::PI.powi(2) / scene.fluid.re;
        let mut worst = 0.0f64;
        while sim.time() < 0.15 {
            sim.step().unwrap();
            let ratio = kinetic_energy(&sim) / e0;
            worst = worst.max((ratio / (2.0 * b * sim.time()).exp() - 1.0).abs());
        }
        eprintln!(
            "Taylor–Green ({correction}) to t = {:.3}: worst relative error of E/E0 {worst:.4}",
            sim.time()
        );
        assert!(worst < 0.05, "{correction}: kinetic energy off by {worst}");
    }
}

/// Time, positions and velocities by their bits: equal also where a value is NaN
/// (`Simulation::save_state` compares as f64, where NaN ≠ NaN).
fn state_bits(sim: &Simulation) -> (u64, [Vec<u64>; 4]) {
    let ps = sim.particles();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    (
        sim.time().to_bits(),
        [bits(&ps.x), bits(&ps.y), bits(&ps.vx), bits(&ps.vy)],
    )
}

/// A fluid particle thrown beyond the speed bound (50 × the reference speed), or given a
/// non-finite velocity, fails the step with that cause, and the state stays that of the step's
/// start: time, positions and velocities bitwise.
#[test]
fn a_runaway_or_non_finite_particle_fails_the_step_with_its_cause() {
    for (speed, cause) in [
        (1.0e4, "reached speed"),
        (f64::NAN, "non-finite velocity"),
        (f64::INFINITY, "non-finite velocity"),
    ] {
        let scene = Scene::load("taylor-green").unwrap();
        let mut sim = Simulation::new(&scene).unwrap();
        sim.step().unwrap();
        let ps = sim.particles_mut();
        let i = (ps.len() / 2..ps.len())
            .find(|&i| ps.kind[i] == Kind::Fluid)
            .unwrap();
        ps.vx[i] = speed;
        let before = state_bits(&sim);
        let error = sim.step().unwrap_err().to_string();
        assert!(error.contains(cause), "vx = {speed}: {error}");
        let after = state_bits(&sim);
        assert!(
            before == after,
            "vx = {speed}: the failed step changed the state"
        );
    }
}

/// Plane Poiseuille flow at steady state: u(y) = 4 U y (1 − y) within 3 % of U at 20
/// particles across (measured: 0.6 %; 4 % high everywhere before the Morris operator's lattice
/// correction, see docs/validation.md).
#[test]
fn poiseuille_profile_at_steady_state() {
    let scene = Scene::load("poiseuille").unwrap();
    let mut sim = Simulation::new(&scene).unwrap();
    sim.advance(scene.time.t_end).unwrap();
    let ps = sim.particles();
    let bins = 10;
    let mut sum = vec![0.0; bins];
    let mut count = vec![0usize; bins];
    for i in 0..ps.len() {
        if ps.kind[i] == Kind::Fluid {
            let b = ((ps.y[i] * bins as f64) as usize).min(bins - 1);
            sum[b] += ps.vx[i];
            count[b] += 1;
        }
    }
    let mut worst = 0.0f64;
    for b in 0..bins {
        let y = (b as f64 + 0.5) / bins as f64;
        let exact = 4.0 * y * (1.0 - y);
        let got = sum[b] / count[b] as f64;
        worst = worst.max((got - exact).abs());
        eprintln!("y = {y:.2}: u = {got:.4}, exact {exact:.4}");
    }
    assert!(worst < 0.03, "profile off by {worst}");
}

/// A resting column under gravity (the Poiseuille channel with the body force turned across
/// it, g = 1 towards y = 0): the pressure grows as ρ0 g (1 − y) within 1 % in the channel's
/// middle. Measured 0.02 %; 4.8 % too steep before the pressure gradient's lattice correction
/// (docs/validation.md).
#[test]
fn hydrostatic_pressure_of_a_resting_column() {
    let scene = Scene::load("poiseuille")
        .unwrap()
        .with_overrides(&["body_force=[0.0, -1.0]".into()])
        .unwrap();
    let mut sim = Simulation::new(&scene).unwrap();
    sim.advance(2.0).unwrap();
    let ps = sim.particles();
    // Least-squares slope of p against y over the fluid in 0.2 < y < 0.8.
    let (mut n, mut sy, mut sp, mut syy, mut syp) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut fastest = 0.0f64;
    for i in 0..ps.len() {
        if ps.kind[i] == Kind::Fluid {
            fastest = fastest.max(ps.vx[i].hypot(ps.vy[i]));
            if ps.y[i] > 0.2 && ps.y[i] < 0.8 {
                let (y, p) = (ps.y[i], ps.p[i]);
                n += 1.0;
                sy += y;
                sp += p;
                syy += y * y;
                syp += y * p;
            }
        }
    }
    let slope = (n * syp - sy * sp) / (n * syy - sy * sy);
    let expected = -scene.fluid.density * 1.0;
    eprintln!("dp/dy = {slope:.5} (expected {expected}), fastest particle {fastest:.2e}");
    assert!(fastest < 0.01, "the column is not at rest: {fastest}");
    assert!(
        (slope / expected - 1.0).abs() < 0.01,
        "dp/dy = {slope}, expected {expected}"
    );
}

/// Inflow and outflow keep the mass books exactly: final = initial + in − out, and the counts
/// of particles agree with the masses.
#[test]
fn mass_bookkeeping_with_inflow_and_outflow() {
    let scene = Scene::load("seed-single")
        .unwrap()
        .with_overrides(&[
            "domain.x_min=-3.0".into(),
            "domain.x_max=5.0".into(),
            "domain.y_min=-2.0".into(),
            "domain.y_max=2.0".into(),
            "particles.spacing=0.1".into(),
            "inflow.ramp_time=0.0".into(),
            "initial.velocity=\"inflow\"".into(),
            "probes=[{x=3.0, y=0.0}]".into(),
        ])
        .unwrap();
    let mut sim = Simulation::new(&scene).unwrap();
    let n0 = sim.fluid_count() as i64;
    sim.advance(1.5).unwrap();
    let t = *sim.totals();
    assert!(t.particles_entered > 100 && t.particles_left > 100, "{t:?}");
    let m = sim.particles().mass[0];
    assert_mass_books(&sim);
    let count = n0 + t.particles_entered as i64 + t.outlet_reentered as i64
        - t.particles_left as i64
        - t.backflow_removed as i64;
    assert_eq!(sim.fluid_count() as i64, count);
    assert!(m > 0.0);
}

/// A short cylinder run is stable (no NaN, bounded density error) and its drag is positive
/// and plausible once the impulsive start has passed.
#[test]
fn short_cylinder_run_is_stable_with_plausible_drag() {
    let scene = Scene::load("re100-compact")
        .unwrap()
        .with_overrides(&[
            "domain.x_min=-4.0".into(),
            "domain.x_max=8.0".into(),
            "domain.y_min=-4.0".into(),
            "domain.y_max=4.0".into(),
            "probes=[{x=3.0, y=0.0}]".into(),
        ])
        .unwrap();
    let mut sim = Simulation::new(&scene).unwrap();
    let mut cd = Vec::new();
    let mut worst = 0.0f64;
    while sim.time() < 3.0 {
        let r = sim.step().unwrap();
        worst = worst.max(r.relaxation.max_error);
        assert!(r.force.cd.is_finite() && r.force.cl.is_finite());
        if sim.time() > 2.0 {
            cd.push(r.force.cd);
        }
    }
    let mean = cd.iter().sum::<f64>() / cd.len() as f64;
    eprintln!("cylinder: mean Cd over t in [2, 3] = {mean:.3}, worst density error {worst:.3}");
    assert!(worst < 0.2);
    assert!(mean > 0.8 && mean < 4.0, "mean Cd {mean}");
}

/// The same run with 1 and 2 threads gives bitwise-equal forces.
#[test]
fn forces_do_not_depend_on_the_thread_count() {
    let scene = small_cylinder();
    let run = |threads: usize| {
        on_threads(threads, || {
            let mut sim = Simulation::new(&scene).unwrap();
            (0..20)
                .map(|_| sim.step().unwrap().force)
                .collect::<Vec<_>>()
        })
    };
    let (one, two) = (run(1), run(2));
    assert_bitwise_equal(&one, &two);
}

/// The reordering interval changes only the order of the sums: forces of the small cylinder
/// with `solver.sort_interval` 3 and the default 25 agree to round-off over 40 steps (relative
/// to the largest force), yet they are not bitwise equal (the interval is live), and each
/// interval repeats itself bitwise.
#[test]
fn the_sort_interval_moves_forces_by_round_off_only() {
    let run = |interval: u64| {
        let scene = small_cylinder()
            .with_overrides(&[format!("solver.sort_interval={interval}")])
            .unwrap();
        let mut sim = Simulation::new(&scene).unwrap();
        (0..40)
            .map(|_| sim.step().unwrap().force)
            .collect::<Vec<_>>()
    };
    let (often, default) = (run(3), run(25));
    assert_bitwise_equal(&often, &run(3));
    let scale = default
        .iter()
        .map(|f| f.fx.abs().max(f.fy.abs()))
        .fold(0.0, f64::max);
    let worst = often
        .iter()
        .zip(&default)
        .map(|(a, b)| (a.fx - b.fx).abs().max((a.fy - b.fy).abs()))
        .fold(0.0, f64::max);
    eprintln!("sort interval 3 against 25: largest force difference {worst:.3e} of {scale:.3e}");
    assert!(worst > 0.0, "the interval changed nothing");
    assert!(worst < 1e-9 * scale, "{worst} against {scale}");
}

/// A solver option on the small cylinder: the run is stable and plausible, its forces do not
/// depend on the thread count, and they differ from the defaults' (the option is live).
fn assert_option_is_stable_and_deterministic(label: &str, option: &str) {
    let changed = small_cylinder().with_overrides(&[option.into()]).unwrap();
    let run = |scene: &Scene, threads: usize, steps: usize| {
        on_threads(threads, || {
            let mut sim = Simulation::new(scene).unwrap();
            let mut worst = 0.0f64;
            let forces: Vec<_> = (0..steps)
                .map(|_| {
                    let r = sim.step().unwrap();
                    worst = worst.max(r.relaxation.max_error);
                    r.force
                })
                .collect();
            assert_mass_books(&sim);
            (forces, worst)
        })
    };
    let (one, _) = run(&changed, 1, 20);
    let (two, _) = run(&changed, 2, 20);
    assert_bitwise_equal(&one, &two);
    let (default, _) = run(&small_cylinder(), 2, 20);
    assert!(one.iter().zip(&default).any(|(a, b)| a.fx != b.fx));
    // To t = 2.5 in the free stream: past the start's transient.
    let (forces, worst) = run(&in_free_stream(changed), 2, 250);
    let late = &forces[150..];
    let mean = late.iter().map(|f| f.cd).sum::<f64>() / late.len() as f64;
    eprintln!("{label}: mean Cd over t in [1.5, 2.5] {mean:.3}, worst density error {worst:.3}");
    assert!(forces.iter().all(|f| f.cd.is_finite() && f.cl.is_finite()));
    assert!(worst < 0.2, "density error {worst}");
    assert!(mean > 0.8 && mean < 4.0, "mean Cd {mean}");
}

/// With each particle's kernel gradient correction (`solver.gradient_correction = "kernel"`)
/// the cylinder run is as stable and plausible as with the defaults, its forces do not depend
/// on the thread count, and they differ from the default path's (the option is live).
#[test]
fn the_kernel_gradient_correction_is_stable_and_deterministic() {
    assert_option_is_stable_and_deterministic(
        "kernel correction",
        "solver.gradient_correction=\"kernel\"",
    );
}

/// `solver.density_correction = "positions"`: a fluid at rest whose particles are disordered
/// (density errors of a few per cent) has its error corrected by moving the particles, and
/// stays at rest with zero pressure; the one-solve default moves them as far but accelerates
/// the fluid too.
#[test]
fn the_density_correction_by_positions_leaves_a_resting_fluid_at_rest() {
    let step_from_disorder = |overrides: &[&str]| {
        let mut overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        // Only the density relaxation moves the particles.
        overrides.push("solver.shifting=0.0".into());
        let scene = Scene::load("taylor-green")
            .unwrap()
            .with_overrides(&overrides)
            .unwrap();
        let mut sim = Simulation::new(&scene).unwrap();
        let d = scene.particles.spacing;
        let ps = sim.particles_mut();
        for i in 0..ps.len() {
            // A fixed disorder of ±0.1 d (no random source: the test repeats exactly).
            let (a, b) = (
                (i as f64 * 0.618_034).fract(),
                (i as f64 * 0.414_214).fract(),
            );
            ps.x[i] += 0.2 * d * (a - 0.5);
            ps.y[i] += 0.2 * d * (b - 0.5);
            ps.vx[i] = 0.0;
            ps.vy[i] = 0.0;
            // No pressure to start from: the vortex's is the scene's initial one.
            ps.p[i] = 0.0;
            ps.apx[i] = 0.0;
            ps.apy[i] = 0.0;
        }
        let r = sim.step().unwrap();
        let ps = sim.particles();
        let speed = (0..ps.len())
            .map(|i| ps.vx[i].hypot(ps.vy[i]))
            .fold(0.0f64, f64::max);
        let pressure = ps.p.iter().fold(0.0f64, |m, p| m.max(p.abs()));
        (speed, pressure, r.relaxation, ps.x.clone(), ps.y.clone())
    };
    // As many iterations as the default's one solve, so that its positions can be compared.
    let (speed, pressure, relaxation, x, y) = step_from_disorder(&[
        "solver.density_correction=\"positions\"",
        "solver.position_iterations=10",
    ]);
    eprintln!("positions: largest speed {speed:e}, |p| {pressure:e}, {relaxation:?}");
    assert_eq!(speed, 0.0);
    assert_eq!(pressure, 0.0);
    // Both solves are counted: the divergence-free one starts converged, the second works.
    assert!(relaxation.iterations >= 1);
    let (speed, _, _, xv, yv) = step_from_disorder(&[]);
    eprintln!("velocities: largest speed {speed:e}");
    assert!(speed > 0.0);
    // The same positions either way (the same solve for them, from a zero pressure), and not
    // those of a step without the correction (the particles are in the same order in all three:
    // the same start sorts them alike).
    assert_eq!((&x, &y), (&xv, &yv));
    let (_, _, _, x0, y0) = step_from_disorder(&["solver.density_relaxation=0.0"]);
    let moved = (0..x.len())
        .map(|i| (x[i] - x0[i]).hypot(y[i] - y0[i]))
        .fold(0.0f64, f64::max);
    eprintln!("the correction moved particles by up to {moved:e}");
    assert!(moved > 0.0);
}

/// The second solve of the position correction starts from the last step's correction: with
/// that warm start its default 2 iterations hold the density error of a cylinder run where
/// 10 iterations hold it, and below that of 2 started from the divergence-free pressure alone.
#[test]
fn the_position_correction_warm_start_converges_in_two_iterations() {
    let mean_error = |overrides: &[&str]| {
        let mut overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        overrides.push("solver.density_correction=\"positions\"".into());
        let scene = small_cylinder().with_overrides(&overrides).unwrap();
        let mut sim = Simulation::new(&scene).unwrap();
        let errors: Vec<f64> = (0..150)
            .map(|_| sim.step().unwrap().relaxation.mean_error)
            .collect();
        // Over the last 50 steps, once the flow has passed the start.
        errors[100..].iter().sum::<f64>() / 50.0
    };
    let warm_two = mean_error(&[]);
    let ten = mean_error(&["solver.position_iterations=10"]);
    // No memory: both solves start afresh, the second from the divergence-free pressure.
    let cold_two = mean_error(&["solver.pressure_memory=0.0"]);
    eprintln!("mean density error: warm 2 {warm_two:.3e}, 10 {ten:.3e}, cold 2 {cold_two:.3e}");
    assert!(warm_two.is_finite() && warm_two > 0.0);
    assert!(
        warm_two <= 1.2 * ten,
        "warm 2 {warm_two:e} against 10 {ten:e}"
    );
    assert!(
        warm_two < 0.8 * cold_two,
        "warm 2 {warm_two:e} against cold 2 {cold_two:e}"
    );
}

/// GMRES(10)'s mean reduction of its pressure equation's residual a step over steps 6–40 of
/// the start-up of `scene` (VTK off, `set` applied).
fn mean_solve_reduction(scene: Scene, set: &[&str]) -> f64 {
    let mut set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    set.push("output.vtk_interval=0.0".into());
    let mut sim = Simulation::new(&scene.with_overrides(&set).unwrap()).unwrap();
    let reductions: Vec<f64> = (0..40)
        .map(|_| {
            let r = sim.step().unwrap().relaxation;
            assert!(r.solve_final_residual.is_finite() && r.solve_initial_residual > 0.0);
            r.solve_final_residual / r.solve_initial_residual
        })
        .collect();
    let mean = reductions[5..].iter().sum::<f64>() / 35.0;
    eprintln!("mean reduction of the pressure equation's residual a step: {mean:.3}");
    mean
}

/// The pressure solve keeps up in a large domain: in `re100-unconfined` (50 × 32 D, 33,000
/// particles) each step's GMRES(10) takes its equation's residual to 0.09 of where it started,
/// on average over steps 6–40 of the start-up (measured 2026-12-24, 428 coarse cells of two
/// sizes). With one cell size, 1.25 D, it took it to 0.13, and with the cells of before
/// (at most 250, 2.5 D wide) to 0.29 only; in a nested layout with a wider finest region a
/// residual falling by a third a step grew, step after step, into a domain-wide oscillation
/// (docs/validation.md, "The coarse cells").
#[test]
fn the_pressure_solve_converges_in_a_large_domain() {
    let mean = mean_solve_reduction(Scene::load("re100-unconfined").unwrap(), &[]);
    assert!(mean < 0.12, "mean reduction {mean:.3}");
}

/// The pressure solve keeps up through six nested levels: `re100-unconfined-wall28.toml`
/// (45,000 particles, 28.3 per diameter at the wall, 8 times that spacing far out) with the
/// defaults' GMRES(10). Its coarse cells follow the particles' size (about twelve of their
/// spacings wide); cells of one size, 35 of the finest spacings wide, kept 0.65 of the residual
/// a step here, and the run failed at t = 1.65. Measured 2026-12-24: 0.26.
#[test]
fn the_pressure_solve_converges_through_six_levels() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes");
    let scene = Scene::from_file(&dir.join("re100-unconfined-wall28.toml")).unwrap();
    assert_eq!(scene.solver.iterations, 10);
    let mean = mean_solve_reduction(scene, &[]);
    assert!(mean < 0.4, "mean reduction {mean:.3}");
}

/// Each step reports its pressure equation's rms residual before and after the corrector's
/// iterations (`solver.csv`'s last two columns): GMRES(10) lowers it in every step of a short
/// cylinder run, and plain PCISPH, whose equation is the density's, reports the density
/// residual's rms.
#[test]
fn the_pressure_equation_residuals_are_reported() {
    for method in ["gmres", "pcisph"] {
        let scene = small_cylinder()
            .with_overrides(&[format!("solver.method=\"{method}\"")])
            .unwrap();
        let mut sim = Simulation::new(&scene).unwrap();
        for _ in 0..20 {
            let r = sim.step().unwrap().relaxation;
            let (start, end) = (r.solve_initial_residual, r.solve_final_residual);
            assert!(
                start.is_finite() && end.is_finite() && end > 0.0,
                "{method}: {r:?}"
            );
            if method == "gmres" {
                assert!(end < start, "{method}: {r:?}");
            }
            // An rms is at least the mean of the magnitudes.
            if method == "pcisph" {
                assert!(end >= r.residual * (1.0 - 1e-12), "{method}: {r:?}");
            }
        }
    }
}

/// A run whose corrector does not keep up is warned about (`karman run` prints it): the small
/// cylinder for 0.3 with GMRES(1) instead of GMRES(10), not with the defaults, and never with
/// plain PCISPH or a tolerance-driven K.
#[test]
fn a_corrector_that_does_not_keep_up_is_warned_about() {
    let run = |set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        let scene = small_cylinder().with_overrides(&set).unwrap();
        let cfg = karman::run::RunConfig {
            t_end: Some(0.3),
            ..Default::default()
        };
        let summary = karman::run::run_scene(&scene, &cfg, &mut |_| {}).unwrap();
        let mean = summary.mean_solve_reduction.expect("a mean reduction");
        (mean, karman::run::corrector_warning(&scene, &summary))
    };
    let (default, none) = run(&[]);
    let (one, warned) = run(&["solver.iterations=1"]);
    let (_, pcisph) = run(&["solver.method=\"pcisph\""]);
    let (_, tolerance) = run(&["solver.tolerance=1e-3"]);
    eprintln!("mean reduction a step: K = 10 {default:.3}, K = 1 {one:.3}");
    assert!(default < 0.35, "{default}");
    assert!(none.is_none());
    assert!(one > karman::run::SLOW_CORRECTOR, "{one}");
    assert!(warned.is_some_and(|w| w.contains("solver.iterations")));
    assert!(pcisph.is_none());
    assert!(tolerance.is_none());
}

/// With the density corrected by the positions the cylinder run is stable and plausible, its
/// forces do not depend on the thread count, and they differ from the one-solve default's.
#[test]
fn the_density_correction_by_positions_is_stable_and_deterministic() {
    assert_option_is_stable_and_deterministic(
        "positions",
        "solver.density_correction=\"positions\"",
    );
}

/// A restored state replays the following steps bitwise (the step depends on the state only).
#[test]
fn restored_state_replays_bitwise() {
    let scene = small_cylinder();
    let mut sim = Simulation::new(&scene).unwrap();
    for _ in 0..7 {
        sim.step().unwrap();
    }
    let saved = sim.save_state();
    let first: Vec<_> = (0..30).map(|_| sim.step().unwrap().force).collect();
    let mut other = Simulation::new(&scene).unwrap();
    other.restore_state(&saved);
    let again: Vec<_> = (0..30).map(|_| other.step().unwrap().force).collect();
    assert_bitwise_equal(&first, &again);
}

/// A fluid particle thrown at the cylinder faster than the wall's pressure can stop it is put
/// back on the surface by the contact rule, counted, and its lost momentum shows in the force.
#[test]
fn a_particle_thrown_into_the_cylinder_stops_at_its_surface() {
    let scene = in_free_stream(small_cylinder());
    let mut sim = Simulation::new(&scene).unwrap();
    for _ in 0..20 {
        sim.step().unwrap();
    }
    let contacts_before = sim.totals().wall_contacts;
    let ps = sim.particles();
    // The fluid particle closest to the front of the cylinder (x < 0, y ≈ 0).
    let i = (0..ps.len())
        .filter(|&i| ps.kind[i] == Kind::Fluid && ps.x[i] < 0.0)
        .min_by(|&a, &b| {
            let r = |k: usize| ps.x[k].hypot(ps.y[k]);
            r(a).total_cmp(&r(b))
        })
        .unwrap();
    let (x0, y0, mass) = (ps.x[i], ps.y[i], ps.mass[i]);
    let (nx, ny) = (x0 / x0.hypot(y0), y0 / x0.hypot(y0));
    // Thrown straight at the centre at ten times the reference speed from just off the
    // surface: the step (Δt cut by the CFL limit to 0.25 h / 10 U) carries it 0.03 D into the
    // body.
    let speed = 10.0 * scene.fluid.reference_velocity;
    let ps = sim.particles_mut();
    (ps.x[i], ps.y[i]) = (0.505 * nx, 0.505 * ny);
    (ps.vx[i], ps.vy[i]) = (-speed * nx, -speed * ny);
    let report = sim.step().unwrap();
    let contacts = report.contacts;
    assert_eq!(contacts.count, 1);
    assert_eq!(sim.totals().wall_contacts, contacts_before + 1);
    // Every fluid particle is outside the body after the step (shifting may move one by at most
    // solver.max_shift · h after the rule).
    let ps = sim.particles();
    let slack = scene.solver.max_shift * scene.smoothing_length();
    for k in (0..ps.len()).filter(|&k| ps.kind[k] == Kind::Fluid) {
        let r = ps.x[k].hypot(ps.y[k]);
        assert!(r >= 0.5 - slack, "particle at r = {r}");
    }
    // What the rule took is the momentum the particle still had into the body after the
    // pressure had slowed it: along its throw, positive and at most m v.
    let along = -(contacts.impulse[0] * nx + contacts.impulse[1] * ny);
    let across = contacts.impulse[0] * ny - contacts.impulse[1] * nx;
    eprintln!(
        "contact impulse {along:.4e} along the throw ({across:.1e} across), m v = {:.4e}",
        mass * speed
    );
    assert!(along > 0.0 && along <= mass * speed * (1.0 + 1e-12));
    assert!(across.abs() < 0.2 * along);
    assert!(report.force.fx.is_finite() && report.force.fy.is_finite());
}

/// With `solver.hydrostatic_balance` a streamwise frame acceleration is balanced by the
/// hydrostatic pressure ρ0 f_x (x − x_max): from one state, steps with and without it move the
/// fluid identically (bitwise), the reported pressure differs by that field, and the force by
/// the Froude–Krylov force ρ0 π R² a. Without the option the fluid feels it.
#[test]
fn a_streamwise_frame_acceleration_adds_its_hydrostatic_pressure_and_froude_krylov_force() {
    let scene = small_cylinder()
        .with_overrides(&[
            "particles.spacing=0.2".into(),
            "solver.hydrostatic_balance=true".into(),
        ])
        .unwrap();
    let mut sim = Simulation::new(&scene).unwrap();
    for _ in 0..20 {
        sim.step().unwrap();
    }
    let start = sim.save_state();
    // Small enough that the body-force limit 0.25 √(h/a) leaves Δt as it is.
    let a = 5.0;
    let (probe_x, probe_y) = (-1.5, 0.3);
    let run = |sim: &mut Simulation, accel: f64| {
        sim.restore_state(&start);
        sim.set_frame_acceleration(accel, 0.0).unwrap();
        let reports: Vec<_> = (0..10).map(|_| sim.step().unwrap()).collect();
        (
            reports,
            sim.particles().clone(),
            sim.probe(probe_x, probe_y),
        )
    };
    let (plain, still, probe_still) = run(&mut sim, 0.0);
    let (pushed, moved, probe_moved) = run(&mut sim, a);
    assert_eq!(still, moved, "the fluid felt the balanced acceleration");
    let rho0 = scene.fluid.density;
    // The fluid feels −a: p_h = ρ0 (−a) (x − x_max), positive upstream.
    let hydrostatic = -rho0 * a * (probe_x - scene.domain.x_max);
    assert!(
        (probe_moved.p - probe_still.p - hydrostatic).abs() < 1e-9 * hydrostatic.abs(),
        "probe p {} against {} + {hydrostatic}",
        probe_moved.p,
        probe_still.p
    );
    assert_eq!(probe_moved.u, probe_still.u);
    let radius = 0.5 * scene.cylinder.as_ref().unwrap().diameter;
    let froude_krylov = rho0 * std::f64::consts::PI * radius * radius * a;
    for (p, q) in plain.iter().zip(&pushed) {
        assert_eq!(p.dt, q.dt);
        assert!(
            (q.force.fx - p.force.fx - froude_krylov).abs() < 1e-9 * froude_krylov,
            "{} − {} against {froude_krylov}",
            q.force.fx,
            p.force.fx
        );
        assert_eq!(q.force.fy, p.force.fy);
    }
    // The default: the fluid feels the acceleration (the far field moves with the frame).
    let felt = scene
        .with_overrides(&["solver.hydrostatic_balance=false".into()])
        .unwrap();
    let step_from_start = |accel: f64| {
        let mut sim = Simulation::new(&felt).unwrap();
        sim.restore_state(&start);
        sim.set_frame_acceleration(accel, 0.0).unwrap();
        sim.step().unwrap();
        sim
    };
    let (unpushed, pushed) = (step_from_start(0.0), step_from_start(a));
    // Unbalanced, the frame's acceleration is not in the hydrostatic pressure: what is there
    // is the bulk flow's (`bulk_flow_acceleration`), the same with and without it.
    assert_eq!(
        pushed.hydrostatic_pressure(),
        unpushed.hydrostatic_pressure()
    );
    assert_ne!(pushed.particles().vx, unpushed.particles().vx);
}

/// Between a prescribed inflow and the outlet, continuity moves the whole column with the
/// inflow: through the start-up ramp, and within one step of a master's jump of the inflow
/// (`Simulation::bulk_flow_acceleration`). Without the bulk acceleration, a start at rest
/// density left the fluid at 0.01 U while a D/d = 20 inflow ramped to 0.19 U.
#[test]
fn the_whole_column_follows_the_inflow_through_its_ramp_and_a_jump() {
    let scene = Scene::load("seed-single")
        .unwrap()
        .with_overrides(&["particles.spacing=0.2".into()])
        .unwrap();
    let mut sim = Simulation::new(&scene).unwrap();
    let mean_u = |sim: &Simulation| {
        let ps = sim.particles();
        let (mut m, mut p) = (0.0, 0.0);
        for i in 0..ps.len() {
            if ps.kind[i] == Kind::Fluid {
                m += ps.mass[i];
                p += ps.mass[i] * ps.vx[i];
            }
        }
        p / m
    };
    let dom = &scene.domain;
    let area = dom.width() * dom.height();
    let ratio = area / (area - 0.25 * std::f64::consts::PI);
    let mut worst = 0.0f64;
    while sim.time() < 0.5 {
        let r = sim.step().unwrap();
        worst = worst.max(r.relaxation.max_error);
        let u_in = sim.ramped_inflow()[0];
        // Within 2.5 % of the inflow's speed at the end of its ramp (it lags by at most 1.8 %:
        // the pressure solve takes back a little of each step's acceleration, which the slow
        // pull returns).
        assert!(
            (mean_u(&sim) - u_in * ratio).abs() < 0.025,
            "t = {}: mean u {} against the inflow's {u_in}",
            sim.time(),
            mean_u(&sim)
        );
    }
    // A master doubles the inflow's target: after one step the column moves at the new speed.
    let before = sim.ramped_inflow()[0];
    sim.set_inflow(2.0, 0.0).unwrap();
    let r = sim.step().unwrap();
    worst = worst.max(r.relaxation.max_error);
    let u_in = sim.ramped_inflow()[0];
    assert!(u_in > 1.5 * before);
    assert!(
        (mean_u(&sim) / (u_in * ratio) - 1.0).abs() < 0.05,
        "mean u {} against the inflow's {u_in}",
        mean_u(&sim)
    );
    assert!(worst < 0.2, "density error {worst}");
}
