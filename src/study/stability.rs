//! Stiff and extreme cases: each states what a sound solver must do and measures what this
//! one does. `karman study stability` runs the full sizes and writes `stability.csv` and
//! `stability.md`; `tests/stability.rs` runs every case at its quick size.
//!
//! The co-simulation cases drive [`Simulation`] through the calls the FMU's `fmi2DoStep`
//! and `fmi2SetReal` map onto (`advance`, `set_inflow`, `set_frame_acceleration`); the FMU's
//! own refusals are tested through fmpy in `tests/python`.

use crate::diagnostics::window;
use crate::particles::Kind;
use crate::scene::Scene;
use crate::solver::{SimError, Simulation};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::time::Instant;

/// How long a case runs: `Quick` for the tests, `Full` for the documented suite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Size {
    Quick,
    Full,
}

/// What a case measured: whether the expectation held, and the figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub passed: bool,
    /// "name = value" figures, in the order measured.
    pub figures: Vec<(String, f64)>,
    /// One line on what happened.
    pub note: String,
}

impl Outcome {
    pub fn figure(&self, name: &str) -> Option<f64> {
        self.figures.iter().find(|(n, _)| n == name).map(|f| f.1)
    }
}

/// How the suite runs: the cases' size, and scene values set in every case's scene before the
/// case's own (`karman study stability --set`), e.g. to run the suite with another solver
/// option. The values a case sets itself — its Re, spacing, domain — win.
#[derive(Debug, Clone)]
pub struct Suite {
    pub size: Size,
    pub set: Vec<String>,
}

impl Suite {
    /// The suite at `size` on the built-in scene as it is.
    pub fn at(size: Size) -> Self {
        Suite {
            size,
            set: Vec::new(),
        }
    }
}

/// A case of the suite.
pub struct Case {
    pub name: &'static str,
    pub group: &'static str,
    pub expectation: &'static str,
    pub run: fn(&Suite) -> Result<Outcome, String>,
}

/// All cases, in the order of the issue: stiff, extreme, co-simulation, resolution, determinism.
pub fn cases() -> Vec<Case> {
    vec![
        Case { name: "re1", group: "stiff", run: re1,
            expectation: "stable; Δt set by the viscous limit 0.125 h²/ν; steady (Cl amplitude < 0.05 after a 0.5 D/U moving average, which the step-to-step particle noise does not survive); Cd above Tritton's unconfined 10.5 (the 10 D periodic height blocks the stream) and below 3× it" },
        Case { name: "re10", group: "stiff", run: re10,
            expectation: "D/d = 10 (5 at the quick size) and the scene's Δt cap raised to 0.05, so that the viscous limit 0.125 h²/ν sets Δt, as for re1; stable and steady (smoothed Cl amplitude < 0.05); Cd above Tritton's unconfined 2.9 and below 2× it" },
        Case { name: "re1e5", group: "extreme", run: re1e5,
            expectation: "no NaN; density error below solver.density_error_limit; no voids or clumps behind the cylinder: at most 1 % of the particles closer than 0.5 d to their nearest, largest gap ≤ 1.5 d, spread (cv) ≤ 0.25" },
        Case { name: "impulsive-start", group: "extreme", run: impulsive_start,
            expectation: "inflow 0 → 1 in one step (no ramp): stable, density error below the limit, Cd finite and positive after the start" },
        Case { name: "inflow-jump", group: "extreme", run: inflow_jump,
            expectation: "inflow 1 → 3 in one step: stable; Δt within the CFL limit C h / 3 of the new speed; density error below the limit" },
        Case { name: "inflow-reversal", group: "extreme", run: inflow_reversal,
            expectation: "inflow 1 → −1: a clear refusal (the inflow strip cannot turn into an outflow), the state unchanged, the run going on" },
        Case { name: "dipole-through-outlet", group: "extreme", run: dipole_through_outlet,
            expectation: "a vortex dipole (Lamb–Oseen, Γ = ±3.77, 1 D apart) leaving through the outlet with its jet against the stream, so that fluid runs back in through part of the outlet: stable to the end, density error below the limit, the inflow through the outlet taken in and counted, the mass books closed; with either outlet pressure (solver.outlet_pressure)" },
        Case { name: "frame-acceleration", group: "extreme", run: frame_acceleration,
            expectation: "a = 100 U²/D streamwise with the inflow held (solver.hydrostatic_balance: the far field does not follow the frame): Δt set by the body-force limit 0.25 √(h/a); stable; the mean Fx shifts by the Froude–Krylov force ρ (πD²/4) a within 5 %" },
        Case { name: "long-communication-step", group: "co-simulation", run: long_step,
            expectation: "one call advancing h = 5 with Δt ≤ 0.005 (0.5 at the quick size): exact end time, ⌈h/Δt⌉ sub-steps, none above the limit, stable" },
        Case { name: "tiny-communication-step", group: "co-simulation", run: tiny_step,
            expectation: "h = 1e-9: one sub-step, the end time exact, Cd within 50 % of the full step's before it (no 1/Δt pressure)" },
        Case { name: "step-size-independence", group: "co-simulation", run: step_size_independence,
            expectation: "from one state, one step of Δt_max, 0.75, 0.5, 0.2, 0.01 and 1e-7 × Δt_max: the same Cd within 1 % (a master's choice of h does not change the force it reads)" },
        Case { name: "zero-and-negative-step", group: "co-simulation", run: zero_negative_step,
            expectation: "h = 0 and h = −0.1: refused with an error naming the value; the state unchanged" },
        Case { name: "non-finite-inputs", group: "co-simulation", run: non_finite_inputs,
            expectation: "NaN / ±Inf inflow, frame acceleration or step: refused; the state unchanged; the next step runs" },
        Case { name: "unstable-step-rollback", group: "co-simulation", run: unstable_rollback,
            expectation: "a step beyond the density error bound: reported with its cause, the state left at the start of the failed step, nothing NaN" },
        Case { name: "coarse-5-per-diameter", group: "resolution", run: coarse,
            expectation: "D/d = 5: stable; Cd between 0.5 and 3 once the start-up is over (full size)" },
        Case { name: "finest-in-10-minutes", group: "resolution", run: finest,
            expectation: "D/d = 20 (≈120,000 particles): stable; measured cost and what 10 minutes buy" },
        Case { name: "threads-1-vs-2", group: "determinism", run: threads,
            expectation: "1 and 2 threads give bitwise-equal forces" },
    ]
}

/// One row of the suite's table.
#[derive(Debug, Clone)]
pub struct CaseResult {
    pub name: String,
    pub group: String,
    pub expectation: String,
    pub outcome: Result<Outcome, String>,
    pub wall_seconds: f64,
}

impl CaseResult {
    pub fn passed(&self) -> bool {
        self.outcome.as_ref().is_ok_and(|o| o.passed)
    }
}

/// Run the cases whose names are in `only` (all when empty).
pub fn run(suite: &Suite, only: &[String], log: &dyn Fn(&str)) -> Result<Vec<CaseResult>, String> {
    // A bad override is one error before any case runs, not one per case.
    suite.scene(false, &[]).map_err(|e| format!("--set: {e}"))?;
    let all = cases();
    for name in only {
        if !all.iter().any(|c| c.name == name) {
            let names: Vec<_> = all.iter().map(|c| c.name).collect();
            return Err(format!(
                "no stability case `{name}` (cases: {})",
                names.join(", ")
            ));
        }
    }
    let mut results = Vec::new();
    for case in all
        .iter()
        .filter(|c| only.is_empty() || only.iter().any(|n| n == c.name))
    {
        log(&format!("{}: running", case.name));
        let t0 = Instant::now();
        let outcome = (case.run)(suite);
        let r = CaseResult {
            name: case.name.into(),
            group: case.group.into(),
            expectation: case.expectation.into(),
            outcome,
            wall_seconds: t0.elapsed().as_secs_f64(),
        };
        log(&format!(
            "{}: {} in {:.1} s — {}",
            case.name,
            if r.passed() {
                "as expected"
            } else {
                "NOT as expected"
            },
            r.wall_seconds,
            describe(&r)
        ));
        results.push(r);
    }
    Ok(results)
}

fn figures_text(o: &Outcome) -> String {
    o.figures
        .iter()
        .map(|(n, v)| format!("{n} = {}", short(*v)))
        .collect::<Vec<_>>()
        .join(", ")
}

fn short(v: f64) -> String {
    if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        format!("{v:.4}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        format!("{v:.3e}")
    }
}

fn describe(r: &CaseResult) -> String {
    match &r.outcome {
        Ok(o) => format!("{}; {}", o.note, figures_text(o)),
        Err(e) => format!("error: {e}"),
    }
}

/// The suite's table in Markdown: case, expectation, outcome, figures.
pub fn markdown(results: &[CaseResult]) -> String {
    let mut s = String::from(
        "| case | group | expectation | outcome | figures | wall s |\n|---|---|---|---|---|---|\n",
    );
    for r in results {
        let (outcome, figures) = match &r.outcome {
            Ok(o) => (
                format!(
                    "{}: {}",
                    if o.passed {
                        "as expected"
                    } else {
                        "**not as expected**"
                    },
                    o.note
                ),
                figures_text(o),
            ),
            Err(e) => (format!("**error**: {e}"), String::new()),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.1} |",
            r.name, r.group, r.expectation, outcome, figures, r.wall_seconds
        );
    }
    s
}

/// The suite as CSV: case,group,passed,expectation,note,figures,wall_seconds.
pub fn write_csv(results: &[CaseResult], path: &std::path::Path) -> Result<(), String> {
    // Whole or not at all: a study that fails while writing leaves the previous table.
    crate::output::write_atomically(path, |out| {
        let mut w = csv::Writer::from_writer(out);
        w.write_record([
            "case",
            "group",
            "passed",
            "expectation",
            "note",
            "figures",
            "wall_seconds",
        ])?;
        for r in results {
            let (note, figures) = match &r.outcome {
                Ok(o) => (o.note.clone(), figures_text(o)),
                Err(e) => (format!("error: {e}"), String::new()),
            };
            w.write_record([
                r.name.clone(),
                r.group.clone(),
                r.passed().to_string(),
                r.expectation.clone(),
                note,
                figures,
                format!("{:.2}", r.wall_seconds),
            ])?;
        }
        w.flush()
    })
    .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Write the markdown table `markdown` made, whole (through a temporary file), after a line
/// naming the suite's overrides if it has any.
pub fn write_markdown(
    suite: &Suite,
    results: &[CaseResult],
    path: &std::path::Path,
) -> Result<String, String> {
    let mut table = String::new();
    if !suite.set.is_empty() {
        let set: Vec<_> = suite.set.iter().map(|s| format!("`{s}`")).collect();
        let _ = writeln!(table, "Set in every case's scene: {}.\n", set.join(", "));
    }
    table.push_str(&markdown(results));
    super::write_text(path, &table)?;
    Ok(table)
}

// ---- scenes ---------------------------------------------------------------------------------

impl Suite {
    /// `seed-single` with the suite's overrides, then the case's own `set`; `compact` shrinks
    /// it first to a 9 × 5 D box with the probe at (3, 0). The cases drive `Simulation`
    /// directly, which writes no outputs: the output settings stay.
    fn scene(&self, compact: bool, set: &[&str]) -> Result<Scene, String> {
        let mut all: Vec<String> = Vec::new();
        if compact {
            all.extend(
                [
                    "domain.x_min=-3.0",
                    "domain.x_max=6.0",
                    "domain.y_min=-2.5",
                    "domain.y_max=2.5",
                    "probes=[{x=3.0, y=0.0}]",
                ]
                .map(String::from),
            );
        }
        all.extend(self.set.iter().cloned());
        all.extend(set.iter().map(|s| s.to_string()));
        Scene::load("seed-single")
            .and_then(|s| s.with_overrides(&all))
            .map_err(|e| e.to_string())
    }
}

fn sim(scene: &Scene) -> Result<Simulation, String> {
    Simulation::new(scene).map_err(|e| e.to_string())
}

/// Figures gathered over a stretch of a run.
#[derive(Debug, Default)]
struct Record {
    t: Vec<f64>,
    dt: Vec<f64>,
    fx: Vec<f64>,
    cd: Vec<f64>,
    cl: Vec<f64>,
    max_density_error: f64,
}

impl Record {
    /// Mean over t ≥ from (0 for none).
    fn mean(&self, v: &[f64], from: f64) -> f64 {
        window::mean(&window::since(&self.t, v, from)).unwrap_or(0.0)
    }
    /// √2 × rms about the mean over t ≥ from of `v` averaged over a sliding window of
    /// `width` in time: shedding survives it, the step-to-step particle noise does not.
    fn smoothed_amplitude(&self, v: &[f64], from: f64, width: f64) -> f64 {
        let mut smoothed = Vec::new();
        let (mut lo, mut sum) = (0, 0.0);
        for hi in 0..v.len() {
            sum += v[hi];
            while self.t[hi] - self.t[lo] > width {
                sum -= v[lo];
                lo += 1;
            }
            if self.t[hi] - width >= from {
                smoothed.push(sum / (hi - lo + 1) as f64);
            }
        }
        window::amplitude(&smoothed).unwrap_or(0.0)
    }
    /// √2 × rms about the mean over t ≥ from (0 for none).
    fn amplitude(&self, v: &[f64], from: f64) -> f64 {
        window::amplitude(&window::since(&self.t, v, from)).unwrap_or(0.0)
    }
}

/// Step to `t_end`, recording; an unstable step is returned as the error.
fn run_to(sim: &mut Simulation, t_end: f64, rec: &mut Record) -> Result<(), String> {
    while sim.time() < t_end - 1e-9 {
        let r = sim.step().map_err(|e| e.to_string())?;
        rec.t.push(sim.time());
        rec.dt.push(r.dt);
        rec.fx.push(r.force.fx);
        rec.cd.push(r.force.cd);
        rec.cl.push(r.force.cl);
        rec.max_density_error = rec.max_density_error.max(r.relaxation.max_error);
    }
    Ok(())
}

fn fig(name: &str, v: f64) -> (String, f64) {
    (name.to_string(), v)
}

// ---- stiff ----------------------------------------------------------------------------------

/// A steady low-Re case: `full` holds the full size's particle spacing and Δt cap (the quick
/// size runs at D/d = 5 on the compact domain).
fn low_re(
    suite: &Suite,
    re: f64,
    published_cd: f64,
    max_factor: f64,
    full: [&str; 2],
) -> Result<Outcome, String> {
    let (compact, t_end, [spacing, dt_max]) = match suite.size {
        Size::Quick => (true, 1.0, ["particles.spacing=0.2", full[1]]),
        Size::Full => (false, if re < 5.0 { 10.0 } else { 30.0 }, full),
    };
    let re_set = format!("fluid.re={re:?}");
    let sc = suite.scene(compact, &[&re_set, spacing, dt_max])?;
    let mut s = sim(&sc)?;
    let mut rec = Record::default();
    run_to(&mut s, t_end, &mut rec)?;
    let h = s.parameters().h_min;
    let viscous = 0.125 * h * h / s.parameters().nu;
    let dt = *rec.dt.last().unwrap_or(&0.0);
    let from = 0.8 * t_end;
    let cd = rec.mean(&rec.cd, from);
    let cl_amp = rec.amplitude(&rec.cl, from);
    // Steady: no shedding. The raw Cl carries the particles' step-to-step noise (reported);
    // a shedding period at Re ≤ 10 would be ≳ 5 D/U, far longer than the 0.5 window.
    let cl_smooth = rec.smoothed_amplitude(&rec.cl, 0.5 * t_end, (0.25 * t_end).min(0.5));
    // The viscous limit must set Δt wherever it lies below the scene's cap.
    let viscous_below_cap = viscous < sc.time.dt_max;
    let dt_is_viscous = (dt - viscous).abs() <= 1e-9 * viscous;
    let steady = cl_smooth < 0.05;
    let plausible = match suite.size {
        Size::Quick => cd.is_finite() && cd > 0.0,
        Size::Full => cd > published_cd && cd < max_factor * published_cd,
    };
    let dt_ok = !viscous_below_cap || dt_is_viscous;
    Ok(Outcome {
        passed: steady && plausible && dt_ok,
        figures: vec![
            fig("dt", dt),
            fig("viscous_limit", viscous),
            fig("cd_mean", cd),
            fig("cd_over_published", cd / published_cd),
            fig("cl_amplitude", cl_amp),
            fig("cl_amplitude_smoothed", cl_smooth),
            fig("max_density_error", rec.max_density_error),
            fig("t_end", t_end),
        ],
        note: format!(
            "Δt = {} ({}), Cd = {cd:.3} over t ≥ {from}",
            short(dt),
            if dt_is_viscous {
                "viscous limit"
            } else if (dt - sc.time.dt_max).abs() <= 1e-9 * dt {
                "scene's dt_max"
            } else {
                "CFL limit"
            }
        ),
    })
}

/// D/d = 5: the viscous limit (0.0085) is below the scene's Δt cap of 0.01.
fn re1(suite: &Suite) -> Result<Outcome, String> {
    low_re(
        suite,
        1.0,
        10.5,
        3.0,
        ["particles.spacing=0.2", "time.dt_max=0.01"],
    )
}

/// D/d = 10 with the cap raised: the viscous limit (0.021) sets Δt. At D/d = 5 it would not
/// (0.085 against the cap), and the particles' noise at 0.5–2 U/D, which a 0.5 D/U average
/// only halves, read as a smoothed Cl amplitude of 0.096 (docs/stability.md).
fn re10(suite: &Suite) -> Result<Outcome, String> {
    low_re(
        suite,
        10.0,
        2.9,
        2.0,
        ["particles.spacing=0.1", "time.dt_max=0.05"],
    )
}

// ---- extreme --------------------------------------------------------------------------------

/// Disorder of the particles behind the cylinder, in units of the particle spacing d:
/// nearest-neighbour distances (smallest, their spread σ/mean, and the share of particles
/// closer than d/2 to their nearest) and the largest gap (the largest distance from a sample
/// point of a d/2 grid to its nearest particle; a square lattice has 0.71).
pub fn wake_disorder(sim: &Simulation) -> Option<[f64; 4]> {
    let scene = sim.scene();
    let c = scene.cylinder.as_ref()?;
    let d = scene.particles.spacing;
    let r = 0.5 * c.diameter;
    let (x0, x1) = (
        c.center[0] + r + 2.0 * d,
        (c.center[0] + 6.0 * c.diameter).min(scene.domain.x_max - 3.0 * d),
    );
    let (y0, y1) = (
        (c.center[1] - 2.0 * c.diameter).max(scene.domain.y_min),
        (c.center[1] + 2.0 * c.diameter).min(scene.domain.y_max),
    );
    let ps = sim.particles();
    let cell = 2.0 * d;
    let key = |x: f64, y: f64| ((x / cell).floor() as i64, (y / cell).floor() as i64);
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for i in 0..ps.len() {
        grid.entry(key(ps.x[i], ps.y[i])).or_default().push(i);
    }
    let nearest = |x: f64, y: f64, skip: Option<usize>| -> f64 {
        let (cx, cy) = key(x, y);
        let mut best = f64::INFINITY;
        for gx in cx - 1..=cx + 1 {
            for gy in cy - 1..=cy + 1 {
                for &j in grid.get(&(gx, gy)).map_or(&[][..], |v| &v[..]) {
                    if Some(j) != skip {
                        best = best.min((ps.x[j] - x).hypot(ps.y[j] - y));
                    }
                }
            }
        }
        best.min(cell)
    };
    let inside = |x: f64, y: f64| x >= x0 && x <= x1 && y >= y0 && y <= y1;
    let nn: Vec<f64> = (0..ps.len())
        .filter(|&i| ps.kind[i] == Kind::Fluid && inside(ps.x[i], ps.y[i]))
        .map(|i| nearest(ps.x[i], ps.y[i], Some(i)))
        .collect();
    if nn.len() < 2 {
        return None;
    }
    let mean = nn.iter().sum::<f64>() / nn.len() as f64;
    let sd = (nn.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / nn.len() as f64).sqrt();
    let min = nn.iter().copied().fold(f64::INFINITY, f64::min);
    let close = nn.iter().filter(|&&v| v < 0.5 * d).count() as f64 / nn.len() as f64;
    let mut gap: f64 = 0.0;
    let step = 0.5 * d;
    let mut y = y0;
    while y <= y1 {
        let mut x = x0;
        while x <= x1 {
            gap = gap.max(nearest(x, y, None));
            x += step;
        }
        y += step;
    }
    Some([min / d, sd / mean, gap / d, close])
}

fn re1e5(suite: &Suite) -> Result<Outcome, String> {
    let (compact, spacing, t_end) = match suite.size {
        Size::Quick => (true, "particles.spacing=0.2", 2.0),
        Size::Full => (false, "particles.spacing=0.1", 30.0),
    };
    let sc = suite.scene(compact, &["fluid.re=100000.0", spacing])?;
    let mut s = sim(&sc)?;
    let mut rec = Record::default();
    run_to(&mut s, t_end, &mut rec)?;
    let [min_nn, cv, gap, close] =
        wake_disorder(&s).ok_or("no fluid particles behind the cylinder")?;
    let limit = sc.solver.density_error_limit;
    let finite = rec.cd.iter().chain(&rec.cl).all(|v| v.is_finite());
    Ok(Outcome {
        passed: finite
            && rec.max_density_error < limit
            && close <= 0.01
            && gap <= 1.5
            && cv <= 0.25,
        figures: vec![
            fig("t_end", t_end),
            fig("max_density_error", rec.max_density_error),
            fig("min_nn_over_d", min_nn),
            fig("close_share", close),
            fig("nn_cv", cv),
            fig("max_gap_over_d", gap),
            fig("cd_mean", rec.mean(&rec.cd, 0.5 * t_end)),
            fig("wall_contacts", s.totals().wall_contacts as f64),
        ],
        note: format!("ran to t = {t_end}; wake disorder measured at the end"),
    })
}

fn impulsive_start(suite: &Suite) -> Result<Outcome, String> {
    // The quick run's second half starts at t = 0.3: before it, the drag of the compact
    // domain swings by ±20 about its mean every 0.1 (the start's pressure pulse), and the mean
    // over [0.15, 0.3] read 0.18 or −0.14 as the initial packing changed.
    let t_end = if suite.size == Size::Quick { 0.6 } else { 3.0 };
    let sc = suite.scene(true, &["inflow.ramp_time=0.0"])?;
    let mut s = sim(&sc)?;
    let mut rec = Record::default();
    run_to(&mut s, t_end, &mut rec)?;
    let first = rec.max_density_error;
    let cd = rec.mean(&rec.cd, 0.5 * t_end);
    Ok(Outcome {
        passed: rec.max_density_error < sc.solver.density_error_limit && cd.is_finite() && cd > 0.0,
        figures: vec![
            fig("max_density_error", first),
            fig("cd_mean_second_half", cd),
            fig("t_end", t_end),
        ],
        note: "inflow 1 from the first step".into(),
    })
}

fn inflow_jump(suite: &Suite) -> Result<Outcome, String> {
    let (t_jump, t_end) = if suite.size == Size::Quick {
        (0.3, 0.6)
    } else {
        (3.0, 6.0)
    };
    let sc = suite.scene(true, &["inflow.ramp_time=0.2"])?;
    let mut s = sim(&sc)?;
    let mut rec = Record::default();
    run_to(&mut s, t_jump, &mut rec)?;
    let dt_before = *rec.dt.last().unwrap_or(&0.0);
    let err_before = rec.max_density_error;
    s.set_inflow(3.0, 0.0).map_err(|e| e.to_string())?;
    let mut after = Record::default();
    run_to(&mut s, t_end, &mut after)?;
    // Every step after the jump, not just the shortest.
    let dt_after = after.dt.iter().copied().fold(0.0, f64::max);
    // The advective limit at the new inflow speed alone (the flow near the cylinder is faster).
    let cfl_limit = sc.time.cfl * s.parameters().h_min / 3.0;
    let limit = sc.solver.density_error_limit;
    Ok(Outcome {
        passed: after.max_density_error < limit && dt_after <= cfl_limit * (1.0 + 1e-9),
        figures: vec![
            fig("dt_before", dt_before),
            fig("dt_after_max", dt_after),
            fig("cfl_limit_at_u_3", cfl_limit),
            fig("max_density_error_before", err_before),
            fig("max_density_error_after", after.max_density_error),
            fig(
                "fx_mean_after",
                after.mean(&after.fx, t_jump + 0.5 * (t_end - t_jump)),
            ),
            fig("wall_contacts", s.totals().wall_contacts as f64),
        ],
        note: format!("jump at t = {t_jump}, run on to t = {t_end}"),
    })
}

fn inflow_reversal(suite: &Suite) -> Result<Outcome, String> {
    let t1 = if suite.size == Size::Quick { 0.1 } else { 1.0 };
    let sc = suite.scene(true, &[])?;
    let mut s = sim(&sc)?;
    let mut rec = Record::default();
    run_to(&mut s, t1, &mut rec)?;
    let before = s.save_state();
    let refusal = s.set_inflow(-1.0, 0.0);
    let unchanged = s.save_state() == before;
    let next = s.step();
    let message = match &refusal {
        Err(e) => e.to_string(),
        Ok(()) => "accepted".into(),
    };
    Ok(Outcome {
        passed: matches!(refusal, Err(SimError::InvalidArgument(_))) && unchanged && next.is_ok(),
        figures: vec![fig("state_unchanged", unchanged as u8 as f64)],
        note: format!(
            "refused: “{message}”; the next step {}",
            if next.is_ok() { "ran" } else { "failed" }
        ),
    })
}

/// A Lamb–Oseen vortex dipole in a uniform stream U = 1, 6 D downstream of the inlet of an
/// 8 × 4 D open channel (periodic in y, no body), its jet pointing upstream: it drifts out at
/// U − Γ/(4πa) = 0.4 while its jet, about 2.4 against the stream, runs back in through the
/// outlet. The wake of a cylinder sheds such pairs at Re = 1000: the fine-only D/d = 20 run
/// failed as one left its domain.
fn dipole_through_outlet(suite: &Suite) -> Result<Outcome, String> {
    let reference = dipole_run(suite, "reference")?;
    let fixed_mean = dipole_run(suite, "fixed-mean")?;
    let mut figures = reference.figures;
    figures.extend(
        fixed_mean
            .figures
            .into_iter()
            .map(|(name, v)| (format!("fixed_mean_{name}"), v)),
    );
    Ok(Outcome {
        passed: reference.passed && fixed_mean.passed,
        figures,
        note: format!(
            "solver.outlet_pressure = \"reference\": {}; \"fixed-mean\": {}",
            reference.note, fixed_mean.note
        ),
    })
}

/// One run of [`dipole_through_outlet`] with the outlet pressure `outlet_pressure`.
fn dipole_run(suite: &Suite, outlet_pressure: &str) -> Result<Outcome, String> {
    let (spacing, t_end) = match suite.size {
        Size::Quick => (0.1, 6.0),
        Size::Full => (0.05, 8.0),
    };
    // The channel, then the suite's overrides, then the values that make this case (the
    // channel's own re, spacing and t_end only fill the keys a scene needs).
    let case = [
        "fluid.re=1000.0".to_string(),
        format!("particles.spacing={spacing}"),
        format!("time.t_end={t_end}"),
        format!("solver.outlet_pressure=\"{outlet_pressure}\""),
    ];
    let sc = Scene::from_toml(
        r#"
name = "dipole-through-outlet"
[domain]
x_min = 0.0
x_max = 8.0
y_min = -2.0
y_max = 2.0
x_boundary = "inflow-outflow"
y_boundary = "periodic"
[inflow]
u = 1.0
ramp_time = 0.0
[initial]
velocity = "inflow"
[fluid]
re = 1000.0
[particles]
spacing = 0.05
[time]
dt_max = 0.01
t_end = 8.0
"#,
    )
    .and_then(|s| s.with_overrides(&suite.set))
    .and_then(|s| s.with_overrides(&case))
    .map_err(|e| e.to_string())?;
    let mut s = sim(&sc)?;
    // Γ/(4πa) = 0.6 with a = 0.5: the counter-clockwise vortex below the axis, the clockwise
    // one above it, so that the flow between them runs upstream.
    let (x0, a, core) = (6.0, 0.5, 0.25);
    let two_pi = 2.0 * std::f64::consts::PI;
    let gamma = 2.0 * two_pi * 0.6 * a;
    let ps = s.particles_mut();
    let mut jet = f64::INFINITY;
    for i in 0..ps.len() {
        if ps.kind[i] != Kind::Fluid {
            continue;
        }
        for (yc, g) in [(-a, gamma), (a, -gamma)] {
            let (dx, dy) = (ps.x[i] - x0, ps.y[i] - yc);
            let r2 = dx * dx + dy * dy;
            let f = g / (two_pi * r2) * (1.0 - (-r2 / (core * core)).exp());
            ps.vx[i] -= f * dy;
            ps.vy[i] += f * dx;
        }
        if (ps.x[i] - x0).abs() < spacing && ps.y[i].abs() < spacing {
            jet = jet.min(ps.vx[i]);
        }
    }
    let mut rec = Record::default();
    let outcome = run_to(&mut s, t_end, &mut rec);
    let t = s.totals();
    let books = t.mass_initial + t.mass_in - t.mass_out;
    let closed = (s.fluid_mass() - books).abs() < 1e-9 * books;
    let limit = sc.solver.density_error_limit;
    let figures = vec![
        fig("t_reached", s.time()),
        fig("jet_u_at_start", jet),
        fig("max_density_error", rec.max_density_error),
        fig("outlet_reentered", t.outlet_reentered as f64),
        fig("mass_books_error", (s.fluid_mass() - books) / books),
    ];
    Ok(match outcome {
        Ok(()) => Outcome {
            passed: rec.max_density_error < limit && closed && t.outlet_reentered > 0,
            figures,
            note: format!("ran to t = {t_end}; the dipole left through the outlet"),
        },
        Err(e) => Outcome {
            passed: false,
            figures,
            note: format!("failed: {e}"),
        },
    })
}

fn frame_acceleration(suite: &Suite) -> Result<Outcome, String> {
    let a = 100.0;
    let (t1, t2) = if suite.size == Size::Quick {
        (0.5, 0.8)
    } else {
        (4.0, 6.0)
    };
    let sc = suite.scene(
        true,
        &[
            "fluid.re=20.0",
            "inflow.ramp_time=0.2",
            "solver.hydrostatic_balance=true",
        ],
    )?;
    let mut s = sim(&sc)?;
    let mut rec = Record::default();
    run_to(&mut s, t1, &mut rec)?;
    let window = 0.25 * (t2 - t1);
    let fx_before = rec.mean(&rec.fx, t1 - window);
    s.set_frame_acceleration(a, 0.0)
        .map_err(|e| e.to_string())?;
    let mut after = Record::default();
    run_to(&mut s, t2, &mut after)?;
    let fx_after = after.mean(&after.fx, t2 - window);
    let c = sc.cylinder.as_ref().ok_or("no cylinder")?;
    let expected = sc.fluid.density * std::f64::consts::PI * c.diameter.powi(2) / 4.0 * a;
    let ratio = (fx_after - fx_before) / expected;
    let h = s.parameters().h_min;
    let body_limit = 0.25 * (h / a).sqrt();
    // Every step under the acceleration, not just the shortest.
    let dt = after.dt.iter().copied().fold(0.0, f64::max);
    Ok(Outcome {
        passed: after.max_density_error < sc.solver.density_error_limit
            && (ratio - 1.0).abs() <= 0.05
            && dt <= body_limit * (1.0 + 1e-9),
        figures: vec![
            fig("a", a),
            fig("dt", dt),
            fig("body_force_limit", body_limit),
            fig("fx_before", fx_before),
            fig("fx_after", fx_after),
            fig("delta_fx_over_froude_krylov", ratio),
            fig("max_density_error", after.max_density_error),
        ],
        note: format!("a = {a} from t = {t1}, Fx averaged over the last {window} of each stretch"),
    })
}

// ---- co-simulation --------------------------------------------------------------------------

fn cosim_scene(suite: &Suite, dt_max: f64) -> Result<Scene, String> {
    let dt = format!("time.dt_max={dt_max:?}");
    suite.scene(true, &["particles.spacing=0.2", &dt])
}

fn long_step(suite: &Suite) -> Result<Outcome, String> {
    let h = if suite.size == Size::Quick { 0.5 } else { 5.0 };
    let dt_max = 0.005;
    let mut s = sim(&cosim_scene(suite, dt_max)?)?;
    let t0 = s.time();
    let reports = s.advance(h).map_err(|e| e.to_string())?;
    let largest = reports.iter().map(|r| r.dt).fold(0.0, f64::max);
    let expected_steps = (h / dt_max).ceil() as usize;
    let f = s.force();
    Ok(Outcome {
        passed: s.time() == t0 + h
            && reports.len() == expected_steps
            && largest <= dt_max * (1.0 + 1e-12)
            && f.cd.is_finite(),
        figures: vec![
            fig("h", h),
            fig("sub_steps", reports.len() as f64),
            fig("largest_sub_step", largest),
            fig("end_time", s.time()),
            fig("cd", f.cd),
        ],
        note: "one advance() call, as one fmi2DoStep".into(),
    })
}

fn tiny_step(suite: &Suite) -> Result<Outcome, String> {
    let mut s = sim(&cosim_scene(suite, 0.01)?)?;
    s.advance(0.2).map_err(|e| e.to_string())?;
    let before = s.force();
    let t0 = s.time();
    let reports = s.advance(1e-9).map_err(|e| e.to_string())?;
    let f = s.force();
    // The force is the pressure's: a short step must not need a larger one than a full step.
    let change = (f.cd - before.cd).abs() / before.cd.abs().max(1e-9);
    Ok(Outcome {
        passed: reports.len() == 1
            && s.time() == t0 + 1e-9
            && f.fx.is_finite()
            && f.fy.is_finite()
            && change < 0.5,
        figures: vec![
            fig("sub_steps", reports.len() as f64),
            fig("time_advanced", s.time() - t0),
            fig("max_density_error", reports[0].relaxation.max_error),
            fig("cd_before", before.cd),
            fig("cd_after", f.cd),
        ],
        note: "h = 1e-9 after t = 0.2".into(),
    })
}

fn step_size_independence(suite: &Suite) -> Result<Outcome, String> {
    let t0 = if suite.size == Size::Quick { 0.3 } else { 2.0 };
    let mut s = sim(&cosim_scene(suite, 0.01)?)?;
    s.advance(t0).map_err(|e| e.to_string())?;
    let start = s.save_state();
    let mut cds = Vec::new();
    for share in [1.0, 0.75, 0.5, 0.2, 0.01, 1e-7] {
        s.restore_state(&start);
        let h = share * s.scene().time.dt_max.min(s.stable_time_step());
        let reports = s.advance(h).map_err(|e| e.to_string())?;
        if reports.len() != 1 {
            return Err(format!("h = {h} took {} steps", reports.len()));
        }
        cds.push(s.force().cd);
    }
    let full = cds[0];
    let spread = cds.iter().map(|c| (c - full).abs()).fold(0.0, f64::max) / full.abs().max(1e-9);
    let mut figures: Vec<_> = [1.0, 0.75, 0.5, 0.2, 0.01, 1e-7]
        .iter()
        .zip(&cds)
        .map(|(share, cd)| fig(&format!("cd_at_{share}_dt"), *cd))
        .collect();
    figures.push(fig("largest_relative_difference", spread));
    Ok(Outcome {
        passed: cds.iter().all(|c| c.is_finite()) && spread < 0.01,
        figures,
        note: format!("one step from the state at t = {t0}"),
    })
}

fn zero_negative_step(suite: &Suite) -> Result<Outcome, String> {
    let mut s = sim(&cosim_scene(suite, 0.01)?)?;
    s.advance(0.05).map_err(|e| e.to_string())?;
    let before = s.save_state();
    let zero = s.advance(0.0);
    let negative = s.advance(-0.1);
    let unchanged = s.save_state() == before;
    let refused = |r: &Result<_, SimError>| matches!(r, Err(SimError::InvalidArgument(_)));
    let msg = |r: &Result<Vec<_>, SimError>| {
        r.as_ref()
            .err()
            .map_or("accepted".to_string(), |e| e.to_string())
    };
    Ok(Outcome {
        passed: refused(&zero) && refused(&negative) && unchanged,
        figures: vec![fig("state_unchanged", unchanged as u8 as f64)],
        note: format!("h = 0: “{}”; h = −0.1: “{}”", msg(&zero), msg(&negative)),
    })
}

fn non_finite_inputs(suite: &Suite) -> Result<Outcome, String> {
    let mut s = sim(&cosim_scene(suite, 0.01)?)?;
    s.advance(0.05).map_err(|e| e.to_string())?;
    let before = s.save_state();
    let (nan, inf) = (f64::NAN, f64::INFINITY);
    let attempts: Vec<(&str, bool)> = vec![
        ("inflow_u = NaN", s.set_inflow(nan, 0.0).is_err()),
        ("inflow_v = Inf", s.set_inflow(1.0, inf).is_err()),
        (
            "frame_ax = NaN",
            s.set_frame_acceleration(nan, 0.0).is_err(),
        ),
        (
            "frame_ay = −Inf",
            s.set_frame_acceleration(0.0, -inf).is_err(),
        ),
        ("h = NaN", s.advance(nan).is_err()),
        ("h = Inf", s.advance(inf).is_err()),
    ];
    let unchanged = s.save_state() == before;
    let next = s.step().map(|r| r.force.cd.is_finite()).unwrap_or(false);
    let refused = attempts.iter().filter(|a| a.1).count();
    let accepted: Vec<&str> = attempts.iter().filter(|a| !a.1).map(|a| a.0).collect();
    Ok(Outcome {
        passed: accepted.is_empty() && unchanged && next,
        figures: vec![
            fig("refused", refused as f64),
            fig("of", attempts.len() as f64),
            fig("state_unchanged", unchanged as u8 as f64),
        ],
        note: if accepted.is_empty() {
            "all refused; the next step ran".into()
        } else {
            format!("accepted: {}", accepted.join(", "))
        },
    })
}

fn unstable_rollback(suite: &Suite) -> Result<Outcome, String> {
    // An impulsive start with a bound far below the first step's density error.
    let sc = suite.scene(
        true,
        &[
            "particles.spacing=0.2",
            "inflow.ramp_time=0.0",
            "solver.density_error_limit=0.001",
        ],
    )?;
    let mut s = sim(&sc)?;
    let before = s.save_state();
    let result = s.step();
    let unchanged = s.save_state() == before;
    let f = s.force();
    let cause = match &result {
        Err(SimError::Unstable { cause, .. }) => cause.clone(),
        Err(e) => format!("other error: {e}"),
        Ok(_) => "the step passed".into(),
    };
    Ok(Outcome {
        passed: matches!(result, Err(SimError::Unstable { .. })) && unchanged && f.fx.is_finite(),
        figures: vec![
            fig("state_unchanged", unchanged as u8 as f64),
            fig("fx_after", f.fx),
        ],
        note: format!("“{cause}”"),
    })
}

// ---- resolution -----------------------------------------------------------------------------

fn coarse(suite: &Suite) -> Result<Outcome, String> {
    let (compact, t_end) = if suite.size == Size::Quick {
        (true, 1.0)
    } else {
        (false, 30.0)
    };
    let sc = suite.scene(compact, &["fluid.re=100.0", "particles.spacing=0.2"])?;
    let mut s = sim(&sc)?;
    let mut rec = Record::default();
    run_to(&mut s, t_end, &mut rec)?;
    let cd = rec.mean(&rec.cd, 0.5 * t_end);
    Ok(Outcome {
        // The quick run ends inside the start-up ramp, whose acceleration adds to the drag.
        passed: rec.max_density_error < sc.solver.density_error_limit
            && cd.is_finite()
            && (suite.size == Size::Quick || (cd > 0.5 && cd < 3.0)),
        figures: vec![
            fig("particles", s.fluid_count() as f64),
            fig("cd_mean_second_half", cd),
            fig("max_density_error", rec.max_density_error),
            fig("t_end", t_end),
        ],
        note: format!("Re = 100, D/d = 5, to t = {t_end}"),
    })
}

fn finest(suite: &Suite) -> Result<Outcome, String> {
    // Quick: D/d = 14 for three steps; full: D/d = 20 for 30 steps on the seed's domain.
    let (spacing, steps) = if suite.size == Size::Quick {
        ("particles.spacing=0.07", 3)
    } else {
        ("particles.spacing=0.05", 30)
    };
    let sc = suite.scene(
        suite.size == Size::Quick,
        &[
            spacing,
            "inflow.ramp_time=0.0",
            "initial.velocity=\"inflow\"",
        ],
    )?;
    let t0 = Instant::now();
    let mut s = sim(&sc)?;
    let setup = t0.elapsed().as_secs_f64();
    let mut rec = Record::default();
    s.step().map_err(|e| e.to_string())?; // warm-up
    let t1 = Instant::now();
    for _ in 0..steps {
        let r = s.step().map_err(|e| e.to_string())?;
        rec.max_density_error = rec.max_density_error.max(r.relaxation.max_error);
        rec.cd.push(r.force.cd);
    }
    let per_step = t1.elapsed().as_secs_f64() / steps as f64;
    let n = s.fluid_count() as f64;
    let dt = s.stable_time_step();
    Ok(Outcome {
        passed: rec.max_density_error < sc.solver.density_error_limit
            && rec.cd.iter().all(|c| c.is_finite()),
        figures: vec![
            fig("particles", n),
            fig("setup_seconds", setup),
            fig("seconds_per_step", per_step),
            fig("particle_steps_per_second", n / per_step),
            fig("steps_in_600_s", 600.0 / per_step),
            fig("simulated_time_in_600_s", 600.0 / per_step * dt),
        ]
        .into_iter()
        .chain(peak_memory_mib().map(|m| fig("peak_memory_mib", m)))
        .collect(),
        note: format!(
            "{steps} steps from a uniform start, {} threads",
            rayon::current_num_threads()
        ),
    })
}

/// Peak resident memory of this process (Linux), MiB.
fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

// ---- determinism ----------------------------------------------------------------------------

fn threads(suite: &Suite) -> Result<Outcome, String> {
    let steps = if suite.size == Size::Quick { 10 } else { 50 };
    let sc = suite.scene(true, &[])?;
    let forces = |threads: usize| -> Result<Vec<[f64; 2]>, String> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| e.to_string())?;
        pool.install(|| {
            let mut s = sim(&sc)?;
            (0..steps)
                .map(|_| {
                    s.step()
                        .map(|r| [r.force.fx, r.force.fy])
                        .map_err(|e| e.to_string())
                })
                .collect()
        })
    };
    let (one, two) = (forces(1)?, forces(2)?);
    let equal = one
        .iter()
        .zip(&two)
        .all(|(a, b)| a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits());
    Ok(Outcome {
        passed: equal && one.len() == steps,
        figures: vec![
            fig("steps", steps as f64),
            fig("bitwise_equal", equal as u8 as f64),
        ],
        note: "Fx and Fy of every step compared by their bits".into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_suites_values_reach_every_case_and_the_cases_own_win() {
        let suite = Suite {
            size: Size::Quick,
            set: vec![
                "solver.gradient_correction=kernel".into(),
                "particles.spacing=0.3".into(),
            ],
        };
        let sc = suite.scene(true, &["particles.spacing=0.2"]).unwrap();
        assert_eq!(
            sc.solver.gradient_correction,
            crate::scene::GradientCorrection::Kernel
        );
        assert_eq!(sc.particles.spacing, 0.2);
        let bad = Suite {
            size: Size::Quick,
            set: vec!["fluid.re=-1.0".into()],
        };
        let err = run(&bad, &[], &|_| {}).unwrap_err();
        assert!(err.contains("fluid.re"), "{err}");
    }

    #[test]
    fn a_square_lattice_has_no_disorder() {
        // The layout's own lattice: packing would move the particles round the cylinder.
        let sc = Suite::at(Size::Quick)
            .scene(
                true,
                &[
                    "particles.spacing=0.2",
                    "initial.velocity=\"inflow\"",
                    "initial.packing_iterations=0",
                ],
            )
            .unwrap();
        let s = sim(&sc).unwrap();
        let [min_nn, cv, gap, close] = wake_disorder(&s).unwrap();
        assert!((min_nn - 1.0).abs() < 1e-6, "{min_nn}");
        assert_eq!(close, 0.0);
        assert!(cv < 1e-6, "{cv}");
        assert!((gap - 0.5f64.sqrt()).abs() < 0.05, "{gap}");
    }

    #[test]
    fn figures_are_found_by_name() {
        let o = Outcome {
            passed: true,
            figures: vec![fig("a", 1.0)],
            note: String::new(),
        };
        assert_eq!(o.figure("a"), Some(1.0));
        assert_eq!(o.figure("b"), None);
    }
}
