//! A whole run of a scene with its outputs: `forces.csv`, `probes.csv`, `vtk/particles.pvd`,
//! vorticity pictures, `mean_fields.csv` and `mean_surface.csv` (when `output.mean_fields` is
//! set) and `summary.json`. Used by the CLI; the library user can drive a [`Simulation`]
//! directly instead.
//!
//! Outputs are flushed as they are written: a run that fails (unstable step, I/O error) or is
//! interrupted leaves valid CSV and VTK files up to that point, and a failed run still writes
//! its `summary.json` with `status = "failed"` and the cause.

use crate::diagnostics::mean_fields::{MeanFields, MeanSurfacePressure};
use crate::diagnostics::wake_figures::scene_wake_figures;
use crate::diagnostics::window;
use crate::output::csv::CsvWriter;
use crate::output::summary::{StageSeconds, Summary};
use crate::output::vtk::VtkSeries;
use crate::scene::Scene;
use crate::solver::Simulation;
use std::io;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Draws a picture of the simulation into a PNG file (provided by the CLI build).
pub type PictureFn = fn(&Simulation, &Path) -> io::Result<()>;

/// Plots a run's force history into a PNG file (provided by the CLI build).
pub type PlotFn = fn(&Series, &str, &Path) -> io::Result<()>;

/// How to run.
#[derive(Clone, Default)]
pub struct RunConfig {
    /// Output folder; `None` writes nothing. An earlier run's outputs in it are removed
    /// before this run writes (see [`crate::output::earlier_run`]); other files stay.
    pub out_dir: Option<PathBuf>,
    /// End time (defaults to the scene's `time.t_end`).
    pub t_end: Option<f64>,
    /// Picture writer for the end of the run and the scene's snapshot times.
    pub picture: Option<PictureFn>,
    /// Force-history plot written at the end (`forces.png`), for scenes with a cylinder.
    pub force_plot: Option<PlotFn>,
}

/// The per-step series a summary is computed from.
#[derive(Debug, Clone, Default)]
pub struct Series {
    pub t: Vec<f64>,
    pub cd: Vec<f64>,
    pub cl: Vec<f64>,
    pub probe_vorticity: Vec<f64>,
    pub density_error: Vec<f64>,
    pub iterations: Vec<usize>,
    /// Each step's pressure-equation residual after its iterations over before them (steps
    /// whose equation started at zero residual are left out).
    pub solve_reduction: Vec<f64>,
    pub fluid_particles: Vec<usize>,
}

/// A run that stopped early: the summary so far (also written to disk) and the cause.
#[derive(Debug)]
pub struct RunFailure {
    pub summary: Box<Summary>,
    pub cause: String,
    /// False if it failed before its first step: the scene could not be built, or the output
    /// folder or its files not be made.
    pub started: bool,
}

impl std::fmt::Display for RunFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.cause)
    }
}

struct Writers {
    dir: PathBuf,
    /// Only for scenes with a cylinder.
    forces: Option<CsvWriter>,
    solver: CsvWriter,
    probes: Option<CsvWriter>,
    vtk: Option<VtkSeries>,
}

impl Writers {
    fn create(dir: &Path, sim: &Simulation) -> io::Result<Writers> {
        // A folder never mixes two runs: an earlier run's outputs go before this one writes
        // (and a path that is a file is refused here).
        crate::output::earlier_run::remove(dir)?;
        std::fs::create_dir_all(dir)?;
        // The scene exactly as run (overrides applied), to repeat or analyse the run.
        std::fs::write(dir.join("scene.toml"), sim.scene().to_toml())?;
        let header = |cols: &[&str]| cols.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let forces = match sim.scene().cylinder {
            Some(_) => Some(CsvWriter::create(
                &dir.join("forces.csv"),
                &header(&["t", "fx", "fy", "cd", "cl"]),
            )?),
            None => None,
        };
        let solver = CsvWriter::create(
            &dir.join("solver.csv"),
            &header(&[
                "t",
                "dt",
                "iterations",
                "residual",
                "density_error_mean",
                "density_error_max",
                "fluid_particles",
                "solve_initial_residual",
                "solve_final_residual",
            ]),
        )?;
        let scene = sim.scene();
        let probes = if scene.probes.is_empty() {
            None
        } else {
            let mut cols = vec!["t".to_string()];
            for (k, _) in scene.probes.iter().enumerate() {
                for q in ["vorticity", "u", "v", "p"] {
                    cols.push(format!("probe{k}_{q}"));
                }
            }
            Some(CsvWriter::create(&dir.join("probes.csv"), &cols)?)
        };
        let vtk = if scene.output.vtk_interval > 0.0 {
            Some(VtkSeries::new(&dir.join("vtk"))?)
        } else {
            None
        };
        Ok(Writers {
            dir: dir.to_path_buf(),
            forces,
            solver,
            probes,
            vtk,
        })
    }
}

/// Run a scene to its end time with the given outputs; `on_step` is called after every step
/// (progress bars).
pub fn run_scene(
    scene: &Scene,
    cfg: &RunConfig,
    on_step: &mut dyn FnMut(&Simulation),
) -> Result<Summary, RunFailure> {
    let started = Instant::now();
    let fail = |summary: Summary, cause: String, started: bool| RunFailure {
        summary: Box::new(summary),
        cause,
        started,
    };
    let mut sim =
        Simulation::new(scene).map_err(|e| fail(Summary::default(), e.to_string(), false))?;
    let t_end = cfg.t_end.unwrap_or(scene.time.t_end);
    let mut series = Series::default();
    let mut writers = match &cfg.out_dir {
        Some(dir) => Some(Writers::create(dir, &sim).map_err(|e| {
            fail(
                Summary::default(),
                format!("cannot write to {}: {e}", dir.display()),
                false,
            )
        })?),
        None => None,
    };
    let mut output_seconds = 0.0;
    let vtk_interval = scene.output.vtk_interval;
    let mut next_vtk = 0.0;
    let mut snapshots: Vec<f64> = scene
        .output
        .snapshots
        .iter()
        .copied()
        .filter(|&t| t < t_end)
        .collect();
    snapshots.sort_by(f64::total_cmp);
    // Fields averaged over every step of the analysis window (as the summary's figures are).
    let means_from = analysis_start(scene, t_end);
    let mut mean_fields = (scene.output.mean_fields > 0.0 && writers.is_some()).then(|| {
        let d = &scene.domain;
        MeanFields::new(
            [d.x_min, d.x_max, d.y_min, d.y_max],
            scene.output.mean_fields,
        )
    });
    let mut mean_surface = match (&mean_fields, &scene.cylinder) {
        (Some(_), Some(c)) => Some(MeanSurfacePressure::new(
            c,
            scene.particles.spacing,
            scene.domain.x_min,
        )),
        _ => None,
    };
    let write_mean_fields = |mean: &MeanFields,
                             surface: &Option<MeanSurfacePressure>,
                             writers: &Option<Writers>|
     -> io::Result<()> {
        let Some(w) = writers else { return Ok(()) };
        if mean.steps() == 0 {
            return Ok(());
        }
        mean.write_csv(&w.dir.join("mean_fields.csv"), scene.fluid.density)?;
        if let Some(s) = surface {
            s.write_csv(
                &w.dir.join("mean_surface.csv"),
                scene.fluid.density,
                scene.fluid.reference_velocity,
                mean.window(),
            )?;
        }
        Ok(())
    };
    let mut outcome: Result<(), String> = Ok(());
    let write_outputs = |sim: &Simulation,
                         report: &crate::solver::StepReport,
                         writers: &mut Option<Writers>,
                         next_vtk: &mut f64,
                         snapshots: &mut Vec<f64>|
     -> io::Result<()> {
        let Some(w) = writers else { return Ok(()) };
        let t = sim.time();
        let f = sim.force();
        if let Some(fw) = &mut w.forces {
            fw.row(&[t, f.fx, f.fy, f.cd, f.cl])?;
        }
        let r = &report.relaxation;
        w.solver.row(&[
            t,
            report.dt,
            r.iterations as f64,
            r.residual,
            r.mean_error,
            r.max_error,
            sim.fluid_count() as f64,
            r.solve_initial_residual,
            r.solve_final_residual,
        ])?;
        if let Some(pw) = &mut w.probes {
            let mut row = vec![t];
            for p in sim.probes() {
                row.extend([p.vorticity, p.u, p.v, p.p]);
            }
            pw.row(&row)?;
        }
        if let Some(vtk) = &mut w.vtk {
            if t + 1e-9 >= *next_vtk {
                vtk.write(sim.particles(), sim.hydrostatic_pressure(), t)?;
                while *next_vtk <= t + 1e-9 {
                    *next_vtk += vtk_interval;
                }
            }
        }
        if let (Some(draw), Some(&first)) = (cfg.picture, snapshots.first()) {
            if t + 1e-9 >= first {
                draw(sim, &w.dir.join(format!("vorticity_t{first:.0}.png")))?;
                snapshots.remove(0);
            }
        }
        Ok(())
    };
    // The initial state is frame 0 of the VTK series.
    if let Some(w) = &mut writers {
        if let Some(vtk) = &mut w.vtk {
            if let Err(e) = vtk.write(sim.particles(), sim.hydrostatic_pressure(), 0.0) {
                outcome = Err(format!("writing VTK: {e}"));
            }
            next_vtk = vtk_interval;
        }
    }
    // A panic inside the solver (a bug, never an expected outcome) ends the run like a failed
    // step: the outputs up to the last good step stay, and summary.json says what happened.
    // The state it leaves may be torn, so nothing is drawn from it afterwards.
    let mut torn = false;
    while outcome.is_ok() && sim.time() < t_end - 1e-9 {
        let remaining = t_end - sim.time();
        let step = guarded(|| {
            if sim.stable_time_step() >= remaining {
                sim.advance(remaining)
                    .map(|r| r.last().copied().unwrap_or_default())
            } else {
                sim.step()
            }
        });
        let step = match step {
            Ok(step) => step,
            Err(message) => {
                outcome = Err(format!(
                    "internal error (panic) in the step from t = {:.6}: {message}",
                    sim.time()
                ));
                torn = true;
                break;
            }
        };
        match step {
            Ok(report) => {
                series.t.push(sim.time());
                series.cd.push(report.force.cd);
                series.cl.push(report.force.cl);
                series.density_error.push(report.relaxation.mean_error);
                series.iterations.push(report.relaxation.iterations);
                let r = &report.relaxation;
                if r.solve_initial_residual > 0.0 && r.solve_final_residual.is_finite() {
                    series
                        .solve_reduction
                        .push(r.solve_final_residual / r.solve_initial_residual);
                }
                series.fluid_particles.push(sim.fluid_count());
                if let Some(p) = sim.scene().probes.first() {
                    series.probe_vorticity.push(sim.probe(p.x, p.y).vorticity);
                }
                let t0 = Instant::now();
                let frames_before = vtk_frame_count(&writers);
                if let Err(e) =
                    write_outputs(&sim, &report, &mut writers, &mut next_vtk, &mut snapshots)
                {
                    outcome = Err(format!("writing outputs: {e}"));
                }
                if let Some(mean) = &mut mean_fields {
                    if sim.time() + 1e-9 >= means_from {
                        mean.add(sim.particles(), sim.hydrostatic_pressure(), sim.time());
                        if let Some(s) = &mut mean_surface {
                            s.add(sim.particles(), sim.hydrostatic_pressure());
                        }
                    }
                    // Rewritten with every VTK frame, so an interrupted run keeps its means.
                    if vtk_frame_count(&writers) > frames_before {
                        if let Err(e) = write_mean_fields(mean, &mean_surface, &writers) {
                            outcome = Err(format!("writing the mean fields: {e}"));
                        }
                    }
                }
                output_seconds += t0.elapsed().as_secs_f64();
                on_step(&sim);
            }
            Err(e) => outcome = Err(e.to_string()),
        }
    }
    // The means so far, also after a failure (they stop at the last good step).
    if let Some(mean) = &mean_fields {
        if let Err(e) = write_mean_fields(mean, &mean_surface, &writers) {
            if outcome.is_ok() {
                outcome = Err(format!("writing the mean fields: {e}"));
            }
        }
    }
    // Closing picture.
    if let (Some(w), Some(draw), false) = (&writers, cfg.picture, torn) {
        let name = if outcome.is_ok() {
            "vorticity_final.png"
        } else {
            "vorticity_at_failure.png"
        };
        if let Err(e) = draw(&sim, &w.dir.join(name)) {
            if outcome.is_ok() {
                outcome = Err(format!("writing picture: {e}"));
            }
        }
    }
    if let (Some(w), Some(plot), true) = (&writers, cfg.force_plot, sim.scene().cylinder.is_some())
    {
        let title = format!(
            "{} (Re = {}): force coefficients",
            sim.scene().name,
            sim.scene().fluid.re
        );
        if let Err(e) = plot(&series, &title, &w.dir.join("forces.png")) {
            if outcome.is_ok() {
                outcome = Err(format!("writing forces.png: {e}"));
            }
        }
    }
    let mut summary = summarize(&sim, &series, started.elapsed().as_secs_f64());
    summary.stage_seconds.output = output_seconds;
    summary.vtk_frames = vtk_frame_count(&writers);
    if let Err(cause) = &outcome {
        summary.status = "failed".into();
        summary.error = Some(cause.clone());
    }
    if let Some(w) = &writers {
        let text = serde_json::to_string_pretty(&summary).expect("summary serialises");
        let written =
            crate::output::write_atomically(&w.dir.join("summary.json"), |f| writeln!(f, "{text}"));
        if let Err(e) = written {
            if outcome.is_ok() {
                outcome = Err(format!("writing summary.json: {e}"));
            }
        }
    }
    match outcome {
        Ok(()) => Ok(summary),
        Err(cause) => Err(fail(summary, cause, true)),
    }
}

/// `f()`, or the message of the panic it raised.
fn guarded<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
        .map_err(|payload| crate::panic_message(&*payload))
}

fn vtk_frame_count(writers: &Option<Writers>) -> usize {
    writers
        .as_ref()
        .and_then(|w| w.vtk.as_ref())
        .map_or(0, |v| v.frame_count())
}

/// Start of the window the summary's figures and the mean fields are taken over: the scene's
/// `analysis.start`, by default the second half of the run. A start at or after the run's end
/// (a run shortened with `--t-end`, or one that failed early) would leave a window of one step
/// or none, whose "mean" Cd is one sample: the second half of the run is taken instead.
pub fn analysis_start(scene: &Scene, t_end: f64) -> f64 {
    match scene.analysis.start {
        Some(start) if start < t_end => start,
        _ => 0.5 * t_end,
    }
}

/// Above this mean reduction a step's GMRES leaves too much of its pressure equation to the
/// next step ([`corrector_warning`]). Measured over whole runs: 0.056 (`re100-unconfined`) to
/// 0.17 (`seed-4-levels`), 0.22 on the 8 × 5 D test cylinder; 0.55–0.8 where the
/// preconditioner's coarse cells were 25–50 spacings wide, and in one layout the leftover grew
/// into a domain-wide oscillation.
pub const SLOW_CORRECTOR: f64 = 0.5;

/// A warning for a run whose GMRES corrector did not keep up (its mean reduction of the
/// pressure equation's residual a step above [`SLOW_CORRECTOR`]), with what to do about it.
/// The plain PCISPH corrector converges slowly by design, and with `solver.tolerance` the
/// iterations stop where the tolerance says (a step whose start is below it does none): neither
/// is warned about.
pub fn corrector_warning(scene: &Scene, summary: &Summary) -> Option<String> {
    let mean = summary.mean_solve_reduction?;
    let fixed_gmres = scene.solver.method == crate::scene::RelaxationMethod::Gmres
        && scene.solver.tolerance.is_none();
    (fixed_gmres && mean > SLOW_CORRECTOR).then(|| {
        format!(
            "the pressure solve kept {mean:.2} of its residual a step on average (GMRES usually \
             leaves 0.05-0.25; solver.csv's solve_initial_residual and solve_final_residual): the \
             corrector is not keeping up, and what it leaves can grow into a pressure \
             oscillation; raise solver.iterations (e.g. to 20) or set solver.tolerance"
        )
    })
}

/// Figures of a run from its series.
pub fn summarize(sim: &Simulation, s: &Series, wall_seconds: f64) -> Summary {
    let scene = sim.scene();
    let totals = sim.totals();
    let t_end = sim.time();
    let start = analysis_start(scene, t_end);
    let figures = scene_wake_figures(
        scene,
        &s.t,
        (&s.cd, &s.cl),
        (!s.probe_vorticity.is_empty()).then_some(&s.probe_vorticity[..]),
        start,
        None,
    );
    let steps = totals.steps.max(1) as f64;
    let particles_mean = if s.fluid_particles.is_empty() {
        sim.fluid_count() as f64
    } else {
        s.fluid_particles.iter().sum::<usize>() as f64 / s.fluid_particles.len() as f64
    };
    let st_times = sim.stage_times();
    Summary {
        scene: scene.name.clone(),
        status: "ok".into(),
        error: None,
        re: scene.fluid.re,
        t_end,
        steps: totals.steps,
        wall_seconds,
        threads: rayon::current_num_threads(),
        particles_mean,
        particles_final: sim.fluid_count(),
        particle_steps_per_second: totals.fluid_particle_steps as f64 / wall_seconds.max(1e-9),
        analysis_start: start,
        strouhal_probe: figures.strouhal_probe,
        strouhal_lift: figures.strouhal_lift,
        cd_mean: figures.cd_mean,
        cl_amplitude: figures.cl_amplitude,
        cl_high_frequency_ratio: figures.cl_high_frequency_ratio,
        mean_iterations: totals.iterations as f64 / steps,
        // The first step's solve starts from no pressure at all and always falls far.
        mean_solve_reduction: s
            .solve_reduction
            .get(1..)
            .and_then(window::mean)
            .filter(|m| m.is_finite()),
        max_density_error: totals.max_density_error,
        mean_density_error: window::mean(&s.density_error).unwrap_or(0.0),
        mass_initial: totals.mass_initial,
        mass_in: totals.mass_in,
        mass_out: totals.mass_out,
        mass_final: sim.fluid_mass(),
        particles_entered: totals.particles_entered,
        particles_left: totals.particles_left,
        backflow_removed: totals.backflow_removed,
        outlet_reentered: totals.outlet_reentered,
        wall_contacts: totals.wall_contacts,
        dt_mean: if totals.steps > 0 { t_end / steps } else { 0.0 },
        vtk_frames: 0,
        stage_seconds: StageSeconds {
            neighbours: st_times.neighbours.as_secs_f64(),
            walls: st_times.walls.as_secs_f64(),
            viscosity: st_times.viscosity.as_secs_f64(),
            relaxation: st_times.relaxation.as_secs_f64(),
            shifting: st_times.shifting.as_secs_f64(),
            split_merge: st_times.split_merge.as_secs_f64(),
            open_boundaries: st_times.open_boundaries.as_secs_f64(),
            output: 0.0,
        },
        packing: *sim.packing(),
        buffers: (!sim.regions().is_empty()).then_some(totals.buffers),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_panic_in_the_step_becomes_the_runs_failure_message() {
        assert_eq!(super::guarded(|| 7), Ok(7));
        let torn: Result<(), String> = super::guarded(|| panic!("torn at {}", 3));
        assert_eq!(torn, Err("torn at 3".to_string()));
        let plain: Result<(), String> = super::guarded(|| panic!("plain"));
        assert_eq!(plain, Err("plain".to_string()));
    }

    /// The scene's start where it lies inside the run; the second half of the run where there
    /// is no start, or where it is not before the run's end (`seed` starts at t = 40).
    #[test]
    fn the_analysis_window_is_never_a_single_step() {
        let scene = crate::Scene::load("seed").unwrap();
        assert_eq!(scene.analysis.start, Some(40.0));
        assert_eq!(super::analysis_start(&scene, 100.0), 40.0);
        assert_eq!(super::analysis_start(&scene, 40.0), 20.0);
        assert_eq!(super::analysis_start(&scene, 10.0), 5.0);
        let mut unset = scene.clone();
        unset.analysis.start = None;
        assert_eq!(super::analysis_start(&unset, 10.0), 5.0);
    }

    /// The Taylor–Green box at spacing 0.1: a run of a few steps in well under a second.
    fn coarse_taylor_green() -> crate::Scene {
        crate::Scene::load("taylor-green")
            .and_then(|s| s.with_overrides(&["particles.spacing=0.1".into()]))
            .unwrap()
    }

    /// An output path that is a file stops the run before its first step, with the reason, and
    /// leaves the file as it was.
    #[test]
    fn an_output_path_that_is_a_file_is_refused_before_the_run() {
        let scene = coarse_taylor_green();
        let file = std::env::temp_dir().join(format!("karman-out-file-{}", std::process::id()));
        std::fs::write(&file, "keep me").unwrap();
        let cfg = super::RunConfig {
            out_dir: Some(file.clone()),
            t_end: Some(0.01),
            ..super::RunConfig::default()
        };
        let failure = super::run_scene(&scene, &cfg, &mut |_| {}).unwrap_err();
        assert!(!failure.started);
        assert!(
            failure.cause.contains("is not a folder"),
            "{}",
            failure.cause
        );
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
        std::fs::remove_file(&file).unwrap();
    }

    /// A run into a folder that holds an earlier one leaves only its own outputs there: the
    /// earlier run's VTK frames and a force table this scene does not write are gone, the
    /// summary is the new run's, and a file of the user's stays.
    #[test]
    fn a_run_replaces_the_earlier_run_in_its_folder_and_nothing_else() {
        let scene = coarse_taylor_green();
        let dir = std::env::temp_dir().join(format!("karman-rerun-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let run = |scene: &crate::Scene, t_end: f64| {
            let cfg = super::RunConfig {
                out_dir: Some(dir.clone()),
                t_end: Some(t_end),
                ..super::RunConfig::default()
            };
            super::run_scene(scene, &cfg, &mut |_| {}).unwrap()
        };
        let framed = scene
            .with_overrides(&["output.vtk_interval=0.005".into()])
            .unwrap();
        run(&framed, 0.02);
        assert!(dir.join("vtk/particles_00001.vtu").is_file());
        std::fs::write(dir.join("forces.csv"), "t,fx,fy,cd,cl\n").unwrap();
        std::fs::write(dir.join("notes.txt"), "keep me").unwrap();

        let unframed = scene
            .with_overrides(&["output.vtk_interval=0.0".into()])
            .unwrap();
        let second = run(&unframed, 0.01);
        assert!(!dir.join("vtk").exists());
        assert!(!dir.join("forces.csv").exists());
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["steps"], second.steps);
        assert_eq!(summary["t_end"], second.t_end);
        assert_eq!(
            std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
            "keep me"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
