//! A Rust host of `karman.fmu`, through the `fmi` crate (an independent FMI 2.0 importer):
//!
//! * `karman-fmu-host check FMU` — import, model description, a short coupled run on the
//!   FMU's `small.toml` scene (inflow driven, lift read), and the documented refusals (NaN
//!   input, negative communication step); exits non-zero on any mismatch.
//! * `karman-fmu-host bench FMU [--steps N] [--h H]` — the same run through the FMU and through
//!   the Rust API (`Simulation::advance`), alternated `--rounds` times (5); prints both wall
//!   times and the FMU's overhead from each side's fastest round (the target: ≤ 2 %).

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::traits::FmiImport;
use std::collections::HashMap;
use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

type Result<T> = std::result::Result<T, String>;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let outcome = match args.first().map(String::as_str) {
        Some("check") if args.len() == 2 => check(Path::new(&args[1])),
        Some("bench") if args.len() >= 2 => bench(Path::new(&args[1]), &args[2..]),
        _ => Err(
            "usage: karman-fmu-host check FMU | bench FMU [--steps N] [--h H] [--rounds R]".into(),
        ),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("karman-fmu-host: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The imported FMU with its value references by name.
struct Fmu {
    import: Fmi2Import,
    vr: HashMap<String, u32>,
}

impl Fmu {
    fn open(path: &Path) -> Result<Fmu> {
        let import: Fmi2Import =
            fmi::import::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let vr = import
            .model_description()
            .model_variables
            .variables
            .iter()
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
        Ok(Fmu { import, vr })
    }

    fn vr(&self, name: &str) -> Result<u32> {
        self.vr
            .get(name)
            .copied()
            .ok_or(format!("the model description has no variable `{name}`"))
    }

    /// An initialised instance of the small scene at Re = 100.
    fn small_instance(&self, name: &str) -> Result<InstanceCS> {
        let mut cs = self
            .import
            .instantiate_cs(name, false, false)
            .map_err(|e| format!("instantiate: {e}"))?;
        cs.setup_experiment(None, 0.0, None)
            .map_err(|e| format!("setup: {e}"))?;
        cs.set_string(&[self.vr("scene")?], &[CString::new("small.toml").unwrap()])
            .map_err(|e| format!("set scene: {e}"))?;
        cs.set_real(&[self.vr("Re")?], &[100.0])
            .map_err(|e| format!("set Re: {e}"))?;
        Common::enter_initialization_mode(&mut cs).map_err(|e| format!("init: {e}"))?;
        Common::exit_initialization_mode(&mut cs).map_err(|e| format!("init: {e}"))?;
        Ok(cs)
    }
}

fn check(path: &Path) -> Result<()> {
    let fmu = Fmu::open(path)?;
    let md = fmu.import.model_description();
    if md.fmi_version != "2.0" {
        return Err(format!("fmiVersion {}", md.fmi_version));
    }
    let cosim = md.co_simulation.as_ref().ok_or("no CoSimulation element")?;
    if cosim.model_identifier != "karman" {
        return Err(format!("modelIdentifier {}", cosim.model_identifier));
    }
    for name in [
        "inflow_u",
        "inflow_v",
        "frame_ax",
        "frame_ay",
        "Fx",
        "Fy",
        "Cd",
        "Cl",
        "probe_vorticity",
        "particle_count",
        "Re",
        "d_small",
        "multiresolution",
        "scene",
        "output_dir",
        "vtk_interval",
    ] {
        fmu.vr(name)?;
    }
    let mut cs = fmu.small_instance("check")?;
    let (u, cd, cl, count) = (
        fmu.vr("inflow_u")?,
        fmu.vr("Cd")?,
        fmu.vr("Cl")?,
        fmu.vr("particle_count")?,
    );
    let mut t = 0.0;
    let mut lift = Vec::new();
    for k in 0..20 {
        cs.set_real(&[u], &[(0.1 * (k + 1) as f64).min(1.0)])
            .map_err(|e| format!("set inflow_u: {e}"))?;
        cs.do_step(t, 0.01, true)
            .map_err(|e| format!("doStep at t = {t}: {e}"))?;
        t += 0.01;
        let mut v = [0.0; 2];
        cs.get_real(&[cd, cl], &mut v)
            .map_err(|e| format!("get Cd, Cl: {e}"))?;
        if !v.iter().all(|x| x.is_finite()) {
            return Err(format!("non-finite Cd, Cl {v:?} at t = {t}"));
        }
        lift.push(v[1]);
    }
    let mut n = [0];
    cs.get_integer(&[count], &mut n)
        .map_err(|e| format!("get particle_count: {e}"))?;
    if !(3000..5000).contains(&n[0]) {
        return Err(format!(
            "particle_count {} for small.toml (about 3,900 expected)",
            n[0]
        ));
    }
    // Refusals: a NaN input and a negative communication step are errors, the state stays.
    if cs.set_real(&[u], &[f64::NAN]).is_ok() {
        return Err("inflow_u = NaN was accepted".into());
    }
    if cs.do_step(t, -0.01, true).is_ok() {
        return Err("a negative communication step was accepted".into());
    }
    println!(
        "karman-fmu-host check: {} imported by the fmi crate; 20 coupled steps on small.toml \
         ({} particles), last Cl {:.4e}; NaN input and h < 0 refused",
        path.display(),
        n[0],
        lift.last().unwrap()
    );
    Ok(())
}

fn bench(path: &Path, rest: &[String]) -> Result<()> {
    let mut steps = 50usize;
    let mut h = 0.01f64;
    let mut rounds = 5usize;
    let mut it = rest.iter();
    while let Some(a) = it.next() {
        let value = it.next().ok_or(format!("{a} needs a value"))?;
        match a.as_str() {
            "--steps" => steps = value.parse().map_err(|e| format!("--steps: {e}"))?,
            "--h" => h = value.parse().map_err(|e| format!("--h: {e}"))?,
            "--rounds" => rounds = value.parse().map_err(|e| format!("--rounds: {e}"))?,
            _ => return Err(format!("unknown option {a}")),
        }
    }
    let fmu = Fmu::open(path)?;
    let scene_file: PathBuf = fmu.import.resource_path().join("small.toml");
    let scene = karman::Scene::from_file(&scene_file)
        .and_then(|s| s.with_overrides(&["fluid.re=100.0".into()]))
        .map_err(|e| e.to_string())?;
    let (u, fx, fy) = (fmu.vr("inflow_u")?, fmu.vr("Fx")?, fmu.vr("Fy")?);
    let through_fmu = || -> Result<f64> {
        let mut cs = fmu.small_instance("bench")?;
        let start = Instant::now();
        let mut t = 0.0;
        let mut out = [0.0; 2];
        for k in 0..steps {
            let inflow = (0.1 * (k + 1) as f64).min(1.0);
            cs.set_real(&[u], &[inflow])
                .map_err(|e| format!("set inflow_u: {e}"))?;
            cs.do_step(t, h, true).map_err(|e| format!("doStep: {e}"))?;
            cs.get_real(&[fx, fy], &mut out)
                .map_err(|e| format!("get Fx, Fy: {e}"))?;
            t += h;
        }
        Ok(start.elapsed().as_secs_f64())
    };
    let through_rust = || -> Result<f64> {
        let mut sim = karman::Simulation::new(&scene).map_err(|e| e.to_string())?;
        let start = Instant::now();
        for k in 0..steps {
            let inflow = (0.1 * (k + 1) as f64).min(1.0);
            sim.set_inflow(inflow, 0.0).map_err(|e| e.to_string())?;
            sim.advance(h).map_err(|e| e.to_string())?;
            let _ = sim.force();
        }
        Ok(start.elapsed().as_secs_f64())
    };
    let (mut fmu_best, mut rust_best) = (f64::INFINITY, f64::INFINITY);
    println!("{:>6} {:>14} {:>14}", "round", "FMU s", "Rust API s");
    for round in 1..=rounds.max(1) {
        let f = through_fmu()?;
        let r = through_rust()?;
        println!("{round:>6} {f:>14.4} {r:>14.4}");
        fmu_best = fmu_best.min(f);
        rust_best = rust_best.min(r);
    }
    println!(
        "small.toml, {steps} communication steps of {h}: FMU {fmu_best:.4} s, Rust API \
         {rust_best:.4} s (best of {rounds}); FMU overhead {:+.2} %",
        100.0 * (fmu_best / rust_best - 1.0)
    );
    Ok(())
}
