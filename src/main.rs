//! `karman`: run scenes from the command line.

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use karman::run::{run_scene, RunConfig};
use karman::scene::{builtin, Scene};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "karman",
    version,
    about = "2D incompressible SPH flow around a cylinder"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene (built-in name or .toml file) and write its outputs.
    Run(RunArgs),
    /// Print a built-in scene as TOML, to copy and edit.
    Scene {
        /// A built-in scene's name (printed as it is kept, with its comments), or a .toml
        /// file (printed as the solver reads it: its `base` merged in, every default filled).
        name: String,
    },
    /// List the built-in scenes.
    Scenes,
    /// The wake's figures (St, mean Cd, Cl amplitude, Cl ratio) of a run folder over another
    /// window than the run's, printed as JSON with summary.json's keys. Given several folders
    /// (an ensemble, e.g. one scene with different `solver.sort_interval`), each run's figures
    /// and their spread: mean, sample standard deviation, min and max, and the scene keys the
    /// runs differ in.
    Analyse {
        /// Folders `karman run` wrote.
        #[arg(required = true, num_args = 1..)]
        dirs: Vec<PathBuf>,
        /// Window start (default: the run's own, from its summary.json).
        #[arg(long)]
        start: Option<f64>,
        /// Window end (default: the last step).
        #[arg(long)]
        end: Option<f64>,
    },
    /// Cost figures: 1 and 2 threads at three particle sizes of seed-single.
    Bench {
        /// Steps timed per configuration (after 3 warm-up steps).
        #[arg(long, default_value_t = 10)]
        steps: usize,
    },
    /// Studies of many runs: error against run time, stability on stiff and extreme cases.
    #[command(subcommand)]
    Study(Study),
}

#[derive(Subcommand)]
enum Study {
    /// Resolution ladder (single- and multi-resolution, Re = 100 and 1000): errors of St, mean
    /// Cd and Cl amplitude against wall time → error-vs-runtime.csv, .md and .png.
    ErrorVsTime {
        /// Coarse ladder to t = 1 (checks the machinery, not the figures).
        #[arg(long, conflicts_with = "finest")]
        quick: bool,
        /// Add a D/d = 20 rung: `seed-single` at d = 0.05 (about 120,000 particles) against the
        /// four-level `seed-4-levels`: four more jobs of 15 to 50 minutes each on one thread,
        /// about an hour on 2 cores. The other jobs are the plain ladder's, whose finished runs
        /// in OUT are reused.
        #[arg(long)]
        finest: bool,
        /// Output folder; each job runs in OUT/runs/NAME (default: out/study/error-vs-time[-quick]).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Jobs run at once, one thread each.
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// Print the jobs as JSON (name, scene, set, t_end, threads, method, re, resolution,
        /// spacing) and stop: the Dask driver (examples/python/sweep.py) runs them.
        #[arg(long)]
        plan: bool,
        /// Run nothing: build the table from the summaries already in OUT/runs.
        #[arg(long)]
        no_run: bool,
        /// Run every job again, even those whose folder holds a finished run of the same scene.
        #[arg(long)]
        rerun: bool,
    },
    /// Stiff and extreme cases, each with its expectation and the outcome measured →
    /// stability.csv and stability.md.
    Stability {
        /// The short versions of the cases (those the tests run).
        #[arg(long)]
        quick: bool,
        /// Output folder (default: out/study/stability[-quick]).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run only these cases (repeatable).
        #[arg(long = "case")]
        cases: Vec<String>,
        /// Set a scene value in every case's scene before the case's own values, e.g.
        /// --set solver.gradient_correction=kernel (repeatable; a case's Re, spacing and
        /// domain stay its own).
        #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
        set: Vec<String>,
    },
}

#[derive(clap::Args, Default)]
struct RunArgs {
    /// Built-in scene name or path to a scene .toml file.
    #[arg(default_value = builtin::DEFAULT)]
    scene: String,
    /// Output folder (default: out/SCENE).
    #[arg(long)]
    out: Option<PathBuf>,
    /// End time (overrides the scene's time.t_end).
    #[arg(long)]
    t_end: Option<f64>,
    /// Override a scene value, e.g. --set fluid.re=200; a number indexes an array, e.g.
    /// --set buffers.0.width=0.5 (repeatable).
    #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
    set: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Replace an earlier run in the output folder (its outputs only; other files stay).
    /// Without it, a folder that holds a run is refused.
    #[arg(long)]
    overwrite: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::Run(RunArgs {
        scene: builtin::DEFAULT.into(),
        ..Default::default()
    })) {
        Command::Run(args) => run(args),
        Command::Scene { name } => match builtin::text(&name) {
            Some(text) => {
                print!("{text}");
                Ok(())
            }
            None if Path::new(&name).is_file() => Scene::from_file(Path::new(&name))
                .map(|scene| print!("{}", scene.to_toml()))
                .map_err(|e| e.to_string()),
            None => Err(format!(
                "no built-in scene `{name}` (built in: {}) and no file of that name",
                builtin::NAMES.join(", ")
            )),
        },
        Command::Scenes => {
            for name in builtin::NAMES {
                println!("{name}");
            }
            Ok(())
        }
        Command::Analyse { dirs, start, end } => analyse(&dirs, start, end),
        Command::Bench { steps } => bench(steps),
        Command::Study(study) => run_study(study),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("karman: error: {msg}");
            ExitCode::FAILURE
        }
    }
}

fn analyse(dirs: &[PathBuf], start: Option<f64>, end: Option<f64>) -> Result<(), String> {
    use karman::output::run_folder::{EnsembleAnalysis, RunFolder};
    let folders = dirs
        .iter()
        .map(|d| RunFolder::read(d))
        .collect::<Result<Vec<_>, _>>()?;
    let json = match folders.as_slice() {
        [one] => serde_json::to_string_pretty(&one.analyse(start, end)?),
        _ => serde_json::to_string_pretty(&EnsembleAnalysis::of(&folders, start, end)?),
    };
    println!("{}", json.map_err(|e| e.to_string())?);
    Ok(())
}

fn run(args: RunArgs) -> Result<(), String> {
    if let Some(n) = args.threads {
        if n == 0 {
            return Err("--threads must be at least 1".into());
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| format!("--threads: {e}"))?;
    }
    let mut scene = Scene::load(&args.scene).map_err(|e| e.to_string())?;
    if !args.set.is_empty() {
        scene = scene.with_overrides(&args.set).map_err(|e| e.to_string())?;
    }
    if let Some(t) = args.t_end {
        if !(t.is_finite() && t > 0.0) {
            return Err(format!("--t-end must be a positive number, got {t}"));
        }
    }
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    check_output_folder(&out, args.overwrite)?;
    let t_end = args.t_end.unwrap_or(scene.time.t_end);
    let cfg = RunConfig {
        out_dir: Some(out.clone()),
        t_end: Some(t_end),
        picture: Some(karman::output::picture::vorticity_png),
        force_plot: Some(karman::output::picture::force_history_png),
    };
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new((t_end * 1000.0).round() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} t = {msg} / {prefix}  ETA {eta}",
        )
        .expect("valid template"),
    );
    bar.set_prefix(format!("{t_end}"));
    eprintln!(
        "karman: running `{}` to t = {t_end}, output in {}",
        scene.name,
        out.display()
    );
    // The window's rule lives in `analysis_start`; say so where it sets the scene's start aside.
    let window_start = karman::run::analysis_start(&scene, t_end);
    if let Some(start) = scene.analysis.start.filter(|&s| s != window_start) {
        eprintln!(
            "karman: note: analysis.start = {start} is not before t_end = {t_end}; the \
             summary's figures are taken over the second half of the run, from t = {window_start}"
        );
    }
    let mut on_step = |sim: &karman::Simulation| {
        bar.set_position((sim.time() * 1000.0).round() as u64);
        bar.set_message(format!("{:.2}", sim.time()));
    };
    let result = run_scene(&scene, &cfg, &mut on_step);
    bar.finish_and_clear();
    let summary = match &result {
        Ok(s) => s,
        Err(f) => &f.summary,
    };
    if let Some(warning) = karman::run::corrector_warning(&scene, summary) {
        eprintln!("karman: warning: {warning}");
    }
    match result {
        Ok(s) => {
            let fmt = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.4}"));
            eprintln!(
                "karman: done: {} steps in {:.1} s, {:.0} fluid particles, St(probe) {}, St(lift) {}, mean Cd {}, Cl amplitude {}",
                s.steps,
                s.wall_seconds,
                s.particles_mean,
                fmt(s.strouhal_probe),
                fmt(s.strouhal_lift),
                fmt(s.cd_mean),
                fmt(s.cl_amplitude)
            );
            eprintln!("karman: summary in {}", out.join("summary.json").display());
            Ok(())
        }
        Err(f) if !f.started => Err(format!("the run could not start: {}", f.cause)),
        Err(f) => Err(format!(
            "run failed at t = {:.4}: {} (outputs up to then are in {})",
            f.summary.t_end,
            f.cause,
            out.display()
        )),
    }
}

/// Refuse, before the scene is built, an output path that is a file, or a folder that holds
/// what a run writes (an earlier run, or a file of one's names) unless `--overwrite` says to
/// replace it: a run is never lost by a repeated command.
fn check_output_folder(out: &Path, overwrite: bool) -> Result<(), String> {
    use karman::output::earlier_run;
    let cannot_write = |e: std::io::Error| format!("cannot write to {}: {e}", out.display());
    let Some(what) = earlier_run::describe(out).map_err(cannot_write)? else {
        return Ok(());
    };
    if !overwrite {
        return Err(format!(
            "{} holds {what}; pass --overwrite to replace it, or --out DIR to write elsewhere",
            out.display()
        ));
    }
    let n = earlier_run::outputs(out).map_err(cannot_write)?.len();
    eprintln!(
        "karman: --overwrite: replacing {what} in {} ({n} files)",
        out.display()
    );
    Ok(())
}

fn run_study(study: Study) -> Result<(), String> {
    use karman::study::{error_vs_time, stability};
    let log = |msg: &str| eprintln!("karman study: {msg}");
    match study {
        Study::ErrorVsTime {
            quick,
            finest,
            out,
            jobs,
            plan,
            no_run,
            rerun,
        } => {
            let ladder = if quick {
                error_vs_time::Ladder::Quick
            } else if finest {
                error_vs_time::Ladder::Finest
            } else {
                error_vs_time::Ladder::Full
            };
            let list = error_vs_time::plan(ladder);
            if plan {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&list).map_err(|e| e.to_string())?
                );
                return Ok(());
            }
            if jobs == 0 {
                return Err("--jobs must be at least 1".into());
            }
            let out = out.unwrap_or_else(|| {
                PathBuf::from(if quick {
                    "out/study/error-vs-time-quick"
                } else {
                    "out/study/error-vs-time"
                })
            });
            let opts = error_vs_time::Options {
                out: out.clone(),
                parallel_jobs: jobs,
                run_missing: !no_run,
                rerun,
            };
            if opts.run_missing {
                error_vs_time::run_jobs(&list, &opts, &log);
            }
            let rows = error_vs_time::collect(&list, &out);
            error_vs_time::write_outputs(&rows, &out)?;
            print!("{}", error_vs_time::markdown(&rows));
            log(&format!(
                "wrote {}/error-vs-runtime.csv, .md and .png",
                out.display()
            ));
            let bad: Vec<_> = rows.iter().filter(|r| r.status != "ok").collect();
            if bad.is_empty() {
                Ok(())
            } else {
                Err(format!(
                    "{} of {} jobs did not finish: {}",
                    bad.len(),
                    rows.len(),
                    bad.iter()
                        .map(|r| format!("{} ({}: {})", r.job, r.status, r.error))
                        .collect::<Vec<_>>()
                        .join("; ")
                ))
            }
        }
        Study::Stability {
            quick,
            out,
            cases,
            set,
        } => {
            let suite = stability::Suite {
                size: if quick {
                    stability::Size::Quick
                } else {
                    stability::Size::Full
                },
                set,
            };
            let out = out.unwrap_or_else(|| {
                PathBuf::from(if quick {
                    "out/study/stability-quick"
                } else {
                    "out/study/stability"
                })
            });
            std::fs::create_dir_all(&out)
                .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
            let results = stability::run(&suite, &cases, &log)?;
            stability::write_csv(&results, &out.join("stability.csv"))?;
            let table = stability::write_markdown(&suite, &results, &out.join("stability.md"))?;
            print!("{table}");
            log(&format!("wrote {}/stability.csv and .md", out.display()));
            let failed: Vec<_> = results
                .iter()
                .filter(|r| !r.passed())
                .map(|r| r.name.as_str())
                .collect();
            if failed.is_empty() {
                Ok(())
            } else {
                Err(format!("not as expected: {}", failed.join(", ")))
            }
        }
    }
}

fn bench(steps: usize) -> Result<(), String> {
    // Each figure is the fastest of this many rounds (`karman::bench::fastest_of`).
    const ROUNDS: usize = 3;
    if steps == 0 {
        return Err("--steps must be at least 1".into());
    }
    let base = Scene::load("seed-single").map_err(|e| e.to_string())?;
    let sized = [0.2, 0.141, 0.1]
        .map(|spacing| base.with_overrides(&[format!("particles.spacing={spacing}")]))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    let configs: Vec<(&Scene, usize)> = sized
        .iter()
        .flat_map(|scene| [(scene, 1), (scene, 2)])
        .collect();
    println!("seed-single at three particle sizes, best of {ROUNDS} alternated rounds:");
    println!(
        "{:>8} {:>7} {:>9} {:>6} {:>9} {:>14} {:>16} {:>10}",
        "spacing",
        "threads",
        "particles",
        "steps",
        "wall_s",
        "particle-steps/s",
        "interactions/s",
        "s/step"
    );
    let rows = karman::bench::fastest_of(&configs, steps, ROUNDS).map_err(|e| e.to_string())?;
    for r in &rows {
        println!(
            "{:>8} {:>7} {:>9} {:>6} {:>9.2} {:>16.3e} {:>16.3e} {:>10.4}",
            r.spacing,
            r.threads,
            r.particles,
            r.steps,
            r.wall_seconds,
            r.particle_steps_per_second,
            r.interactions_per_second,
            r.seconds_per_step
        );
    }
    let two: Vec<_> = rows.iter().filter(|r| r.threads == 2).collect();
    if let (Some(small), Some(large)) = (two.first(), two.last()) {
        let exponent = (large.seconds_per_step / small.seconds_per_step).ln()
            / (large.particles as f64 / small.particles as f64).ln();
        println!(
            "cost per step grows as N^{exponent:.2} (2 threads, {} → {} particles)",
            small.particles, large.particles
        );
        let steps_to_end = base.time.t_end / base.time.dt_max;
        println!(
            "projected seed-single to t = {}: {:.0} s on 2 threads ({} steps of {:.4} s)",
            base.time.t_end,
            large.seconds_per_step * steps_to_end,
            steps_to_end,
            large.seconds_per_step
        );
    }
    for pair in rows.chunks(2) {
        if let [one, two] = pair {
            println!(
                "spacing {}: 2 threads / 1 thread speed-up {:.2}",
                one.spacing,
                one.seconds_per_step / two.seconds_per_step
            );
        }
    }
    // Multi-resolution against fine only, both started in the free stream (inflow everywhere,
    // no ramp) so that particles cross the buffer from the first step.
    println!(
        "\nseed (multi-resolution) vs seed-single, 2 threads, started in the free stream, best of {ROUNDS} alternated rounds:"
    );
    println!(
        "{:>12} {:>9} {:>15} {:>6} {:>9} {:>10} {:>16} {:>12} {:>20}",
        "scene",
        "particles",
        "pairs/particle",
        "steps",
        "wall_s",
        "s/step",
        "particle-steps/s",
        "split/merge",
        "projected to t_end s"
    );
    let scenes = ["seed", "seed-single"]
        .map(|name| {
            Scene::load(name).and_then(|s| {
                s.with_overrides(&[
                    "initial.velocity=\"inflow\"".into(),
                    "inflow.ramp_time=0.0".into(),
                ])
            })
        })
        .into_iter()
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    let configs: Vec<(&Scene, usize)> = scenes.iter().map(|scene| (scene, 2)).collect();
    let best = karman::bench::fastest_of(&configs, steps, ROUNDS).map_err(|e| e.to_string())?;
    let mut pair = Vec::new();
    for (scene, r) in scenes.iter().zip(best) {
        let projected = r.seconds_per_step * scene.time.t_end / scene.time.dt_max;
        println!(
            "{:>12} {:>9} {:>15.2} {:>6} {:>9.2} {:>10.4} {:>16.3e} {:>11.1}% {:>20.0}",
            r.scene,
            r.particles,
            r.pairs_per_step / r.particles as f64,
            r.steps,
            r.wall_seconds,
            r.seconds_per_step,
            r.particle_steps_per_second,
            100.0 * r.split_merge_share,
            projected
        );
        pair.push(r);
    }
    if let [multi, single] = &pair[..] {
        println!(
            "seed / seed-single: particles {:.3}, pairs {:.3}, wall time {:.3}",
            multi.particles as f64 / single.particles as f64,
            multi.pairs_per_step / single.pairs_per_step,
            multi.seconds_per_step / single.seconds_per_step
        );
    }
    Ok(())
}
