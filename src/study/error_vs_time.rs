//! Error against run time: a ladder of resolutions, single-resolution (`seed-single`) and
//! multi-resolution (`seed`; `seed-4-levels` on the optional D/d = 20 rung), at Re = 100 and
//! Re = 1000, each run to its end and its St, mean Cd and Cl amplitude compared with two
//! references:
//!
//! * the published values for the unconfined cylinder (design.md; the ladder's domain is
//!   10 D high, so blockage is part of this error), and
//! * the same domain's converged value: Richardson-extrapolated from the three finest
//!   single-resolution runs where they converge monotonically, else the finest run itself.
//!
//! Every job is a `karman run` of a built-in scene with overrides ([`plan`]), written into
//! `OUT/runs/NAME/`; the table is built from those folders' `summary.json` alone ([`collect`]),
//! so a study interrupted and started again reuses what finished, and a sweep run elsewhere
//! (the Dask driver, `examples/python/sweep.py`) gives the same rows.

use super::{relative_error, write_text};
use crate::run::{run_scene, RunConfig};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The ladder to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ladder {
    /// D/d = 5, 7.07, 10 to t = 100: the documented study (about two hours on one core).
    Full,
    /// `Full` and a D/d = 20 rung: fine particles everywhere (about 120,000) against the
    /// four-level `seed-4-levels` (about 38,000), which at this resolution is the layout the
    /// buffers are for (four more jobs, about 1.7 hours on one core).
    Finest,
    /// D/d = 4 and 5 to t = 1: checks that the machinery works (CI), not the figures.
    Quick,
}

/// One run of the study: `karman run SCENE --set ... --t-end T --threads N`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Folder name under `OUT/runs/`, unique in the plan.
    pub name: String,
    /// "single" (fine particles only) or "multi" (buffers).
    pub method: String,
    pub re: f64,
    /// Particles per cylinder diameter of the finest level, D/d.
    pub resolution: f64,
    /// Finest particle spacing d.
    pub spacing: f64,
    pub scene: String,
    pub set: Vec<String>,
    pub t_end: f64,
    pub threads: usize,
}

impl Job {
    /// The job's scene, validated.
    pub fn scene(&self) -> Result<Scene, String> {
        let scene = Scene::load(&self.scene).map_err(|e| e.to_string())?;
        scene.with_overrides(&self.set).map_err(|e| e.to_string())
    }
}

/// The jobs of a ladder, in the order they are listed (and run).
pub fn plan(ladder: Ladder) -> Vec<Job> {
    let (spacings, t_end): (&[f64], f64) = match ladder {
        Ladder::Full => (&[0.2, 0.1414, 0.1], 100.0),
        Ladder::Finest => (&[0.2, 0.1414, 0.1, 0.05], 100.0),
        Ladder::Quick => (&[0.25, 0.2], 1.0),
    };
    let mut jobs = Vec::new();
    for re in [100.0, 1000.0] {
        for method in ["single", "multi"] {
            for &d in spacings {
                let scene = match method {
                    "single" => "seed-single",
                    // With two levels, D/d = 20 would leave most of the domain fine; four
                    // levels (0.05 to 0.1414) keep the coarse particles of `seed` outside.
                    _ if d <= 0.05 => "seed-4-levels",
                    _ => "seed",
                };
                let mut set = vec![
                    format!("fluid.re={re:?}"),
                    format!("particles.spacing={d:?}"),
                    // The study reads summaries; VTK frames would only fill the disk.
                    "output.vtk_interval=0.0".to_string(),
                ];
                if re < 500.0 && ladder != Ladder::Quick {
                    // At Re = 100 the street is periodic from t ≈ 50 (docs/validation.md).
                    set.push("analysis.start=60.0".to_string());
                }
                jobs.push(Job {
                    name: format!("{method}-re{re}-d{d}"),
                    method: method.into(),
                    re,
                    resolution: 1.0 / d,
                    spacing: d,
                    scene: scene.into(),
                    set,
                    t_end,
                    threads: 1,
                });
            }
        }
    }
    jobs
}

/// Published values for the unconfined cylinder (design.md): the middle of each range.
pub fn published_reference(re: f64) -> Option<[f64; 3]> {
    // [St, mean Cd, Cl amplitude]
    if (re - 100.0).abs() < 1e-9 {
        Some([0.1655, 1.335, 0.33])
    } else if (re - 1000.0).abs() < 1e-9 {
        Some([0.24, 1.5, 1.4])
    } else {
        None
    }
}

/// How the study runs its jobs.
#[derive(Debug, Clone)]
pub struct Options {
    pub out: PathBuf,
    /// Jobs run at once (each with its job's thread count).
    pub parallel_jobs: usize,
    /// Run the jobs whose folder holds no finished run of the same scene (else only collect).
    pub run_missing: bool,
    /// Run every job again, even if its folder holds a finished run of the same scene.
    pub rerun: bool,
}

/// A job's folder.
pub fn run_dir(out: &Path, job: &Job) -> PathBuf {
    out.join("runs").join(&job.name)
}

/// Compare the run's `scene.toml` with the job's scene; the output settings do not change the
/// physics and are left out.
fn same_scene(dir: &Path, job: &Job) -> Result<(), String> {
    let path = dir.join("scene.toml");
    let mut ran = Scene::load(path.to_str().unwrap_or_default())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let wanted = job.scene()?;
    ran.output = wanted.output.clone();
    if ran.to_toml() == wanted.to_toml() {
        Ok(())
    } else {
        Err(format!(
            "{} is not the job's scene (run with other settings)",
            path.display()
        ))
    }
}

fn read_summary(dir: &Path) -> Result<Value, String> {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("no summary.json in {} ({e})", dir.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// A job that could not start (e.g. a bad override) leaves a failed summary, so that the
/// table says why instead of missing a row.
pub fn write_failure_summary(dir: &Path, job: &Job, cause: &str) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let summary = serde_json::json!({ "scene": job.scene, "status": "failed", "error": cause });
    write_text(
        &dir.join("summary.json"),
        &(serde_json::to_string_pretty(&summary).expect("json") + "\n"),
    )
}

/// Run one job in-process on its own thread pool, writing into its folder. A panic is caught
/// and recorded like any failure, so one job cannot take the study's table down.
fn run_job(job: &Job, dir: &Path) -> Result<(), String> {
    // A rerun interrupted midway must not leave the previous run's summary beside the new
    // scene.toml, where it would pass for a finished run of this job.
    match std::fs::remove_file(dir.join("summary.json")) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => {
            return Err(format!(
                "cannot remove the old summary in {}: {e}",
                dir.display()
            ))
        }
    }
    let outcome =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_job_inner(job, dir)));
    let result = outcome.unwrap_or_else(|panic| {
        let what = panic
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "unknown panic".into());
        Err(format!("the run panicked: {what}"))
    });
    if let Err(cause) = &result {
        if !dir.join("summary.json").exists() {
            write_failure_summary(dir, job, cause)?;
        }
    }
    result
}

fn run_job_inner(job: &Job, dir: &Path) -> Result<(), String> {
    let scene = job.scene()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(job.threads.max(1))
        .build()
        .map_err(|e| format!("thread pool: {e}"))?;
    let cfg = RunConfig {
        out_dir: Some(dir.to_path_buf()),
        t_end: Some(job.t_end),
        picture: Some(crate::output::picture::vorticity_png),
        force_plot: Some(crate::output::picture::force_history_png),
    };
    pool.install(|| run_scene(&scene, &cfg, &mut |_| {}))
        .map(|_| ())
        .map_err(|f| f.cause)
}

/// Run the jobs that need running (`opts`), `parallel_jobs` at a time; `log` hears of each
/// start and end. Failures are recorded in the job's folder, not returned.
pub fn run_jobs(jobs: &[Job], opts: &Options, log: &(dyn Fn(&str) + Sync)) {
    let queue: Mutex<VecDeque<&Job>> = Mutex::new(
        jobs.iter()
            // A job is finished when its row would say "ok" (same scene, run to its end).
            .filter(|job| opts.rerun || read_row(job, &opts.out).status != "ok")
            .collect(),
    );
    let skipped = jobs.len() - queue.lock().expect("queue").len();
    if skipped > 0 {
        log(&format!(
            "{skipped} job(s) already finished in {} (reused; --rerun runs them again)",
            opts.out.join("runs").display()
        ));
    }
    std::thread::scope(|scope| {
        for _ in 0..opts.parallel_jobs.max(1) {
            scope.spawn(|| loop {
                let Some(job) = queue.lock().expect("queue").pop_front() else {
                    break;
                };
                let dir = run_dir(&opts.out, job);
                log(&format!("{}: running to t = {}", job.name, job.t_end));
                let started = std::time::Instant::now();
                match run_job(job, &dir) {
                    Ok(()) => log(&format!(
                        "{}: done in {:.1} s",
                        job.name,
                        started.elapsed().as_secs_f64()
                    )),
                    Err(cause) => log(&format!("{}: FAILED: {cause}", job.name)),
                }
            });
        }
    });
}

/// One row of `error-vs-runtime.csv`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Row {
    pub job: String,
    pub method: String,
    pub re: f64,
    pub resolution: f64,
    pub spacing: f64,
    pub particles: Option<f64>,
    pub wall_seconds: Option<f64>,
    pub steps: Option<f64>,
    pub threads: Option<f64>,
    /// St from the probe's vorticity (the paper's measure).
    pub st: Option<f64>,
    pub st_lift: Option<f64>,
    pub cd_mean: Option<f64>,
    pub cl_amplitude: Option<f64>,
    /// Published references and the relative errors against them.
    pub reference: Option<[f64; 3]>,
    pub err: [Option<f64>; 3],
    /// Same-domain references (Richardson or finest single run) and the errors against them.
    pub domain_reference: [Option<DomainReference>; 3],
    pub err_domain: [Option<f64>; 3],
    /// "ok", "failed", "missing" or "stale".
    pub status: String,
    pub error: String,
}

/// The same domain's converged value of one quantity at one Re.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DomainReference {
    pub value: f64,
    /// Observed order of convergence, when extrapolated.
    pub order: Option<f64>,
    /// Why the finest value stands in, when not extrapolated ("" when extrapolated).
    pub why_not_extrapolated: &'static str,
}

impl DomainReference {
    pub fn kind(&self) -> &'static str {
        if self.order.is_some() {
            "richardson"
        } else {
            "finest-single"
        }
    }

    /// The finest single-resolution value, standing in for the limit for the reason given.
    fn finest(value: f64, why: &'static str) -> Self {
        DomainReference {
            value,
            order: None,
            why_not_extrapolated: why,
        }
    }
}

pub const QUANTITIES: [&str; 3] = ["st", "cd", "cl"];

/// Rows of the study from the jobs' folders.
pub fn collect(jobs: &[Job], out: &Path) -> Vec<Row> {
    let mut rows: Vec<Row> = jobs.iter().map(|job| read_row(job, out)).collect();
    for re in distinct(rows.iter().map(|r| r.re)) {
        let domain = domain_references(&rows, re);
        for row in rows.iter_mut().filter(|r| r.re == re) {
            let values = [row.st, row.cd_mean, row.cl_amplitude];
            row.reference = published_reference(re);
            for q in 0..3 {
                row.err[q] = relative_error(values[q], row.reference.map(|r| r[q]));
                row.domain_reference[q] = domain[q];
                row.err_domain[q] = relative_error(values[q], domain[q].map(|d| d.value));
            }
        }
    }
    rows
}

fn distinct(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for v in values {
        if !out.contains(&v) {
            out.push(v);
        }
    }
    out
}

fn read_row(job: &Job, out: &Path) -> Row {
    let dir = run_dir(out, job);
    let mut row = Row {
        job: job.name.clone(),
        method: job.method.clone(),
        re: job.re,
        resolution: job.resolution,
        spacing: job.spacing,
        ..Default::default()
    };
    let summary = match read_summary(&dir) {
        Ok(s) => s,
        Err(e) => {
            row.status = "missing".into();
            row.error = e;
            return row;
        }
    };
    let num = |key: &str| summary.get(key).and_then(Value::as_f64);
    row.status = summary
        .get("status")
        .and_then(Value::as_str)
        .unwrap_or("failed")
        .to_string();
    row.error = summary
        .get("error")
        .and_then(Value::as_str)
        .unwrap_or_default()
        .to_string();
    row.wall_seconds = num("wall_seconds");
    row.steps = num("steps");
    row.threads = num("threads");
    row.particles = num("particles_mean");
    if row.status == "ok" {
        if let Err(e) = same_scene(&dir, job) {
            row.status = "stale".into();
            row.error = e;
        } else if num("t_end").map_or(true, |t| (t - job.t_end).abs() > 1e-6) {
            row.status = "stale".into();
            row.error = format!(
                "the run ended at t = {:?}, the job at {}",
                num("t_end"),
                job.t_end
            );
        }
    }
    if row.status == "ok" {
        row.st = num("strouhal_probe");
        row.st_lift = num("strouhal_lift");
        row.cd_mean = num("cd_mean");
        row.cl_amplitude = num("cl_amplitude");
    }
    row
}

/// Richardson extrapolation from the three finest single-resolution runs where they converge
/// monotonically; otherwise the finest single-resolution value. The spacings need not shrink
/// by a constant ratio (the `Finest` ladder's last step is 2, the others √2).
fn domain_references(rows: &[Row], re: f64) -> [Option<DomainReference>; 3] {
    let mut single: Vec<&Row> = rows
        .iter()
        .filter(|r| r.re == re && r.method == "single" && r.status == "ok")
        .collect();
    single.sort_by(|a, b| b.spacing.total_cmp(&a.spacing));
    let mut refs = [None; 3];
    for q in 0..3 {
        let values: Vec<(f64, f64)> = single
            .iter()
            .filter_map(|r| [r.st, r.cd_mean, r.cl_amplitude][q].map(|v| (r.spacing, v)))
            .collect();
        refs[q] = match values.len() {
            0 => None,
            1 | 2 => values
                .last()
                .map(|&(_, v)| DomainReference::finest(v, "fewer than three runs")),
            n => Some(richardson([values[n - 3], values[n - 2], values[n - 1]])),
        };
    }
    refs
}

/// Extrapolate from three (spacing, value) points, coarsest first, assuming f(d) = f₀ + C dᵖ;
/// the finest value when the three do not converge monotonically at an order in [0.5, 4].
/// With a constant refinement ratio r the order is ln(e₁₂/e₂₃)/ln r; with unequal ratios it
/// solves (d₁ᵖ − d₂ᵖ)/(d₂ᵖ − d₃ᵖ) = e₁₂/e₂₃, whose left side grows with p, by bisection.
pub fn richardson(points: [(f64, f64); 3]) -> DomainReference {
    let [(d1, f1), (d2, f2), (d3, f3)] = points;
    let (e12, e23) = (f1 - f2, f2 - f3);
    // Monotone, and at an order a consistent scheme can have: an order near 0 would put the
    // "limit" far outside the data.
    let (p_min, p_max) = (0.5, 4.0);
    if !(d1 > d2 && d2 > d3 && d3 > 0.0) {
        return DomainReference::finest(f3, "spacings not decreasing");
    }
    if e12 * e23 <= 0.0 {
        return DomainReference::finest(f3, "not monotone");
    }
    let ratio = e12 / e23;
    let mismatch = |p: f64| (d1.powf(p) - d2.powf(p)) / (d2.powf(p) - d3.powf(p)) - ratio;
    if mismatch(p_min) > 0.0 {
        return DomainReference::finest(f3, "apparent order below 0.5");
    }
    if mismatch(p_max) < 0.0 {
        return DomainReference::finest(f3, "apparent order above 4");
    }
    let (mut lo, mut hi) = (p_min, p_max);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if mismatch(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let p = 0.5 * (lo + hi);
    DomainReference {
        value: f3 - e23 / ((d2 / d3).powf(p) - 1.0),
        order: Some(p),
        why_not_extrapolated: "",
    }
}

const COLUMNS: [&str; 27] = [
    "job",
    "method",
    "re",
    "resolution",
    "spacing",
    "particles",
    "wall_seconds",
    "steps",
    "threads",
    "st",
    "st_lift",
    "cd_mean",
    "cl_amplitude",
    "err_st",
    "err_cd",
    "err_cl",
    "ref_st",
    "ref_cd",
    "ref_cl",
    "st_domain",
    "cd_domain",
    "cl_domain",
    "err_st_domain",
    "err_cd_domain",
    "err_cl_domain",
    "status",
    "error",
];

/// Write the rows as CSV (empty cells where a figure could not be measured).
pub fn write_csv(rows: &[Row], path: &Path) -> Result<(), String> {
    let fail = |e: csv::Error| format!("cannot write {}: {e}", path.display());
    let mut w = csv::Writer::from_path(path).map_err(fail)?;
    w.write_record(COLUMNS).map_err(fail)?;
    let num = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v}"));
    for r in rows {
        let mut rec = vec![
            r.job.clone(),
            r.method.clone(),
            format!("{}", r.re),
            format!("{}", r.resolution),
            format!("{}", r.spacing),
            num(r.particles),
            num(r.wall_seconds),
            num(r.steps),
            num(r.threads),
            num(r.st),
            num(r.st_lift),
            num(r.cd_mean),
            num(r.cl_amplitude),
        ];
        rec.extend(r.err.iter().map(|&e| num(e)));
        rec.extend((0..3).map(|q| num(r.reference.map(|v| v[q]))));
        rec.extend(r.domain_reference.iter().map(|d| num(d.map(|d| d.value))));
        rec.extend(r.err_domain.iter().map(|&e| num(e)));
        rec.push(r.status.clone());
        rec.push(r.error.clone());
        w.write_record(&rec).map_err(fail)?;
    }
    w.flush()
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// The table and the findings in Markdown: the rows, the same-domain references with their
/// observed orders, and what multi-resolution costs to reach the finest single run's error.
pub fn markdown(rows: &[Row]) -> String {
    let fig = |v: Option<f64>, digits: usize| v.map_or("–".into(), |v| format!("{v:.digits$}"));
    let mut s = String::new();
    s.push_str("| method | Re | D/d | particles | wall s | St | mean Cd | Cl amp. | err St | err Cd | err Cl | status |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {:.2} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.method,
            r.re,
            r.resolution,
            fig(r.particles, 0),
            fig(r.wall_seconds, 0),
            fig(r.st, 4),
            fig(r.cd_mean, 3),
            fig(r.cl_amplitude, 3),
            percent(r.err[0]),
            percent(r.err[1]),
            percent(r.err[2]),
            if r.error.is_empty() {
                r.status.clone()
            } else {
                format!("{}: {}", r.status, r.error)
            },
        ));
    }
    s.push_str(
        "\nErrors are relative to the published unconfined values (St, mean Cd, Cl amplitude): ",
    );
    s.push_str("Re = 100: 0.1655, 1.335, 0.33; Re = 1000: 0.24, 1.5, 1.4.\n\n");
    s.push_str("Same-domain reference (three finest single-resolution runs):\n\n");
    s.push_str("| Re | quantity | reference | kind | observed order | err of multi at finest D/d |\n|---|---|---|---|---|---|\n");
    for re in distinct(rows.iter().map(|r| r.re)) {
        let finest_multi = rows
            .iter()
            .filter(|r| r.re == re && r.method == "multi" && r.status == "ok")
            .min_by(|a, b| a.spacing.total_cmp(&b.spacing));
        let Some(any) = rows.iter().find(|r| r.re == re) else {
            continue;
        };
        for q in 0..3 {
            let d = any.domain_reference[q];
            s.push_str(&format!(
                "| {re} | {} | {} | {} | {} | {} |\n",
                QUANTITIES[q],
                fig(d.map(|d| d.value), 4),
                d.map_or("–", |d| d.kind()),
                match d {
                    Some(DomainReference { order: Some(p), .. }) => format!("{p:.2}"),
                    Some(d) => format!("– ({})", d.why_not_extrapolated),
                    None => "–".into(),
                },
                percent(finest_multi.and_then(|m| m.err_domain[q])),
            ));
        }
    }
    s.push_str("\nCost of multi-resolution to reach the finest single-resolution run's error, against the published values:\n\n");
    s.push_str(&cost_to_reach(rows, |r, q| r.err[q]));
    s.push_str("\nThe same against the same domain's Richardson-extrapolated value (quantities whose single-resolution runs converge monotonically):\n\n");
    s.push_str(&cost_to_reach(rows, |r, q| {
        r.domain_reference[q]
            .filter(|d| d.order.is_some())
            .and(r.err_domain[q])
    }));
    s
}

/// A relative error as "12.3 %", "–" where unmeasured.
fn percent(v: Option<f64>) -> String {
    v.map_or("–".into(), |v| format!("{:.1} %", 100.0 * v))
}

/// For each Re and quantity: the cheapest multi-resolution run whose error (`err`) is at most
/// the finest single-resolution run's, and its share of that run's wall time.
fn cost_to_reach(rows: &[Row], err: impl Fn(&Row, usize) -> Option<f64>) -> String {
    let mut s = String::new();
    for re in distinct(rows.iter().map(|r| r.re)) {
        let ok = |m: &str| {
            let mut v: Vec<&Row> = rows
                .iter()
                .filter(|r| r.re == re && r.method == m && r.status == "ok")
                .collect();
            v.sort_by(|a, b| a.spacing.total_cmp(&b.spacing));
            v
        };
        let (single, multi) = (ok("single"), ok("multi"));
        let Some(finest) = single.first() else {
            continue;
        };
        for q in 0..3 {
            let Some(target) = err(finest, q) else {
                continue;
            };
            let cheapest = multi
                .iter()
                .filter(|m| err(m, q).is_some_and(|e| e <= target))
                .filter_map(|m| m.wall_seconds.map(|w| (w, m)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            s.push_str(&match (cheapest, finest.wall_seconds) {
                (Some((w, m)), Some(ws)) => format!(
                    "- Re = {re}, {}: finest single (D/d = {:.2}) {} in {ws:.0} s; multi D/d = {:.2} reaches {} in {w:.0} s = {:.2} of it\n",
                    QUANTITIES[q], finest.resolution, percent(Some(target)), m.resolution, percent(err(m, q)), w / ws
                ),
                _ => format!(
                    "- Re = {re}, {}: finest single (D/d = {:.2}) {}; no multi-resolution run reaches it\n",
                    QUANTITIES[q], finest.resolution, percent(Some(target))
                ),
            });
        }
    }
    s
}

/// Everything the study writes into `OUT`: `error-vs-runtime.csv`, `.md` and `.png`.
pub fn write_outputs(rows: &[Row], out: &Path) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    write_csv(rows, &out.join("error-vs-runtime.csv"))?;
    write_text(&out.join("error-vs-runtime.md"), &markdown(rows))?;
    crate::output::picture::error_vs_time_png(rows, &out.join("error-vs-runtime.png"))
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn richardson_recovers_a_second_order_sequence() {
        // f(d) = 1 + d²: at d = 0.4, 0.2, 0.1 (r = 2) the limit is 1 and the order 2.
        let r = richardson([(0.4, 1.16), (0.2, 1.04), (0.1, 1.01)]);
        assert!((r.value - 1.0).abs() < 1e-12, "{r:?}");
        assert!((r.order.unwrap() - 2.0).abs() < 1e-9);
        // Oscillating: no extrapolation, the finest value.
        let r = richardson([(0.4, 1.1), (0.2, 0.9), (0.1, 1.05)]);
        assert_eq!((r.value, r.order), (1.05, None));
        assert_eq!(r.why_not_extrapolated, "not monotone");
    }

    #[test]
    fn richardson_with_unequal_refinement_ratios() {
        // The Finest ladder's last three spacings (ratios √2 and 2); f(d) = 2 − 3 d^1.5.
        let f = |d: f64| 2.0 - 3.0 * d.powf(1.5);
        let r = richardson([0.1414, 0.1, 0.05].map(|d| (d, f(d))));
        assert!((r.order.unwrap() - 1.5).abs() < 1e-9, "{r:?}");
        assert!((r.value - 2.0).abs() < 1e-9, "{r:?}");
        // Converging monotonically but at an order outside [0.5, 4]: the finest value.
        let g = |d: f64| 1.0 + d.powf(0.2);
        let r = richardson([0.1414, 0.1, 0.05].map(|d| (d, g(d))));
        assert_eq!((r.value, r.order), (g(0.05), None));
        assert_eq!(r.why_not_extrapolated, "apparent order below 0.5");
        let g = |d: f64| 1.0 + d.powi(6);
        let r = richardson([0.1414, 0.1, 0.05].map(|d| (d, g(d))));
        assert_eq!((r.value, r.order), (g(0.05), None));
        assert_eq!(r.why_not_extrapolated, "apparent order above 4");
    }

    #[test]
    fn plan_names_are_unique_and_scenes_valid() {
        for (ladder, count) in [(Ladder::Quick, 8), (Ladder::Full, 12), (Ladder::Finest, 16)] {
            let jobs = plan(ladder);
            assert_eq!(jobs.len(), count);
            let mut names: Vec<_> = jobs.iter().map(|j| j.name.as_str()).collect();
            names.sort();
            names.dedup();
            assert_eq!(names.len(), jobs.len());
            for job in &jobs {
                let scene = job.scene().unwrap();
                assert_eq!(scene.fluid.re, job.re);
                assert_eq!(scene.particles.spacing, job.spacing);
                assert_eq!(scene.buffers.is_empty(), job.method == "single");
            }
        }
        // The Finest ladder is the Full one and a rung: a study run without the rung is reused.
        let (full, finest) = (plan(Ladder::Full), plan(Ladder::Finest));
        assert!(full.iter().all(|j| finest.contains(j)));
        let four_levels = finest
            .iter()
            .find(|j| j.name == "multi-re1000-d0.05")
            .unwrap();
        assert_eq!(four_levels.scene, "seed-4-levels");
        assert_eq!(four_levels.scene().unwrap().buffers.len(), 3);
    }

    #[test]
    fn missing_and_failed_runs_are_rows_with_their_cause() {
        let out = std::env::temp_dir().join(format!("karman-evt-{}", std::process::id()));
        let jobs = plan(Ladder::Quick);
        write_failure_summary(&run_dir(&out, &jobs[0]), &jobs[0], "worker died: test").unwrap();
        let rows = collect(&jobs, &out);
        assert_eq!(rows.len(), jobs.len());
        assert_eq!(rows[0].status, "failed");
        assert_eq!(rows[0].error, "worker died: test");
        assert!(rows[1..].iter().all(|r| r.status == "missing"));
        let csv = out.join("t.csv");
        write_csv(&rows, &csv).unwrap();
        let text = std::fs::read_to_string(&csv).unwrap();
        assert_eq!(text.lines().count(), jobs.len() + 1);
        assert!(text.starts_with("job,method,re,resolution,spacing,particles,wall_seconds"));
        std::fs::remove_dir_all(&out).unwrap();
    }
}
