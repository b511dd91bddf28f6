//! Reading a `karman run` output folder back: its scene (`scene.toml`), the force and probe
//! series (`forces.csv`, `probes.csv`) and the summary's analysis window (`summary.json`), so
//! that `karman analyse` can take the wake's figures over another window than the run's —
//! once the transient is seen to last longer than the scene expected — without running again.

use crate::diagnostics::wake_figures::{scene_wake_figures, WakeFigures};
use crate::scene::Scene;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// A run folder's series, one sample per step.
#[derive(Debug, Clone)]
pub struct RunFolder {
    pub dir: PathBuf,
    pub scene: Scene,
    /// The window start the run's `summary.json` used, if the folder has one.
    pub summary_start: Option<f64>,
    pub t: Vec<f64>,
    pub cd: Vec<f64>,
    pub cl: Vec<f64>,
    /// The first probe's vorticity (`probe0_vorticity` of `probes.csv`), if the run had probes.
    pub probe_vorticity: Option<Vec<f64>>,
}

/// The figures of one window of a run folder (printed as JSON by `karman analyse`; the keys
/// are `summary.json`'s).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowAnalysis {
    pub folder: String,
    pub scene: String,
    pub analysis_start: f64,
    pub analysis_end: f64,
    /// Steps in the window.
    pub samples: usize,
    #[serde(flatten)]
    pub figures: WakeFigures,
}

impl RunFolder {
    /// Read the folder a `karman run` wrote.
    pub fn read(dir: &Path) -> Result<RunFolder, String> {
        if !dir.is_dir() {
            return Err(format!("no run folder at {}", dir.display()));
        }
        let scene_path = dir.join("scene.toml");
        if !scene_path.is_file() {
            return Err(format!(
                "{} is not a run folder: it has no scene.toml",
                dir.display()
            ));
        }
        let scene = Scene::from_file(&scene_path).map_err(|e| e.to_string())?;
        let summary_start = std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
            .and_then(|v| v.get("analysis_start").and_then(|s| s.as_f64()));
        let forces = read_columns(&dir.join("forces.csv"), &["t", "cd", "cl"])?;
        let [t, cd, cl] = <[Vec<f64>; 3]>::try_from(forces).expect("three columns asked");
        let probes_path = dir.join("probes.csv");
        let probe_vorticity = if scene.probes.is_empty() || !probes_path.is_file() {
            None
        } else {
            let columns = read_columns(&probes_path, &["t", "probe0_vorticity"])?;
            let [tp, w] = <[Vec<f64>; 2]>::try_from(columns).expect("two columns asked");
            // The two files are written step by step: an interrupted run may have one row more
            // in the first. Beyond that their times must agree.
            let n = t.len().min(tp.len());
            if t.len().abs_diff(tp.len()) > 1 || t[..n] != tp[..n] {
                return Err(format!(
                    "{} and forces.csv are not of the same steps ({} and {} rows)",
                    probes_path.display(),
                    tp.len(),
                    t.len()
                ));
            }
            Some(w)
        };
        let n = probe_vorticity
            .as_ref()
            .map_or(t.len(), |w| w.len().min(t.len()));
        let mut folder = RunFolder {
            dir: dir.to_path_buf(),
            scene,
            summary_start,
            t,
            cd,
            cl,
            probe_vorticity,
        };
        folder.t.truncate(n);
        folder.cd.truncate(n);
        folder.cl.truncate(n);
        if let Some(w) = &mut folder.probe_vorticity {
            w.truncate(n);
        }
        Ok(folder)
    }

    /// The wake's figures over start ≤ t ≤ end. `start` defaults to the run's own window
    /// (`summary.json`, else the scene's `analysis.start`, else the second half), `end` to the
    /// last step.
    pub fn analyse(&self, start: Option<f64>, end: Option<f64>) -> Result<WindowAnalysis, String> {
        let (Some(&first), Some(&last)) = (self.t.first(), self.t.last()) else {
            return Err(format!("{}: forces.csv has no steps", self.dir.display()));
        };
        for (name, value) in [("--start", start), ("--end", end)] {
            if value.is_some_and(|v| !v.is_finite()) {
                return Err(format!("{name} must be a finite time"));
            }
        }
        let start = start
            .or(self.summary_start)
            .unwrap_or_else(|| crate::run::analysis_start(&self.scene, last));
        let end_time = end.unwrap_or(last);
        if start >= end_time {
            return Err(format!(
                "the window is empty: start {start} is not before end {end_time}"
            ));
        }
        let samples = self
            .t
            .iter()
            .filter(|&&t| t >= start && t <= end_time)
            .count();
        if samples == 0 {
            return Err(format!(
                "no steps in [{start}, {end_time}]: the run's steps span [{first}, {last}]"
            ));
        }
        let figures = scene_wake_figures(
            &self.scene,
            &self.t,
            (&self.cd, &self.cl),
            self.probe_vorticity.as_deref(),
            start,
            end,
        );
        Ok(WindowAnalysis {
            folder: self.dir.display().to_string(),
            scene: self.scene.name.clone(),
            analysis_start: start,
            analysis_end: end_time.min(last),
            samples,
            figures,
        })
    }
}

/// One figure over the runs of an ensemble that have it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spread {
    /// Runs that gave the figure (a run without it, e.g. no Strouhal number, is left out).
    pub runs: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1); 0 for a single run.
    pub std: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    fn of(values: impl Iterator<Item = Option<f64>>) -> Option<Spread> {
        let v: Vec<f64> = values.flatten().collect();
        let n = v.len();
        if n == 0 {
            return None;
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        Some(Spread {
            runs: n,
            mean,
            std: var.sqrt(),
            min: v.iter().copied().fold(f64::INFINITY, f64::min),
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
    }
}

/// The figures of several run folders over the same window, and their spread: e.g. runs of
/// one scene differing only in `solver.sort_interval` (round-off alone), to tell a difference
/// between two layouts from what round-off moves (`karman analyse DIR DIR ...`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnsembleAnalysis {
    pub runs: Vec<WindowAnalysis>,
    /// The scene keys (dotted paths) whose values differ between the runs, output settings
    /// aside: what the ensemble varies.
    pub scenes_differ_in: Vec<String>,
    /// Each figure's spread over the runs that have it.
    #[serde(flatten)]
    pub spread: WakeFigures<Option<Spread>>,
}

impl EnsembleAnalysis {
    /// Each folder over the window `start`..`end` (each run's own where not given).
    pub fn of(
        folders: &[RunFolder],
        start: Option<f64>,
        end: Option<f64>,
    ) -> Result<EnsembleAnalysis, String> {
        if folders.is_empty() {
            return Err("no run folders".into());
        }
        let runs = folders
            .iter()
            .map(|f| f.analyse(start, end))
            .collect::<Result<Vec<_>, _>>()?;
        let per_run: Vec<[Option<f64>; 5]> = runs.iter().map(|r| r.figures.into_array()).collect();
        let spread = std::array::from_fn(|k| Spread::of(per_run.iter().map(|figures| figures[k])));
        Ok(EnsembleAnalysis {
            scenes_differ_in: differing_keys(folders.iter().map(|f| &f.scene)),
            spread: WakeFigures::from_array(spread),
            runs,
        })
    }
}

/// Dotted paths of the leaf values (arrays whole) that are not the same in every scene;
/// `output` and `name` left out.
fn differing_keys<'a>(scenes: impl Iterator<Item = &'a Scene>) -> Vec<String> {
    fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
        for (key, value) in table {
            let path = if prefix.is_empty() {
                key.clone()
            } else {
                format!("{prefix}.{key}")
            };
            match value {
                toml::Value::Table(t) => flatten(&path, t, out),
                v => out.push((path, v.clone())),
            }
        }
    }
    let leaves: Vec<std::collections::BTreeMap<String, toml::Value>> = scenes
        .map(|scene| {
            let mut table: toml::Table = toml::from_str(&scene.to_toml()).unwrap_or_default();
            table.remove("output");
            table.remove("name");
            let mut out = Vec::new();
            flatten("", &table, &mut out);
            out.into_iter().collect()
        })
        .collect();
    let keys: std::collections::BTreeSet<&String> = leaves.iter().flat_map(|l| l.keys()).collect();
    keys.into_iter()
        .filter(|k| leaves.iter().any(|l| l.get(*k) != leaves[0].get(*k)))
        .cloned()
        .collect()
}

/// The named columns of a CSV file of numbers with a header row. A last row cut short (a run
/// killed while writing it) is left out; any other row that is not numbers is an error.
fn read_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, String> {
    let at = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let text = std::fs::read_to_string(path).map_err(|e| at(&e))?;
    let whole = text.ends_with('\n');
    let mut reader = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let header = reader.headers().map_err(|e| at(&e))?.clone();
    let index: Vec<usize> = names
        .iter()
        .map(|name| {
            header
                .iter()
                .position(|h| h == *name)
                .ok_or_else(|| at(&format!("no column `{name}` in its header")))
        })
        .collect::<Result<_, _>>()?;
    let mut columns = vec![Vec::new(); names.len()];
    let records: Vec<_> = reader.records().collect();
    let rows = records.len();
    for (k, record) in records.into_iter().enumerate() {
        let last_cut_short = k + 1 == rows && !whole;
        let parsed = record.map_err(|e| at(&e)).and_then(|r| {
            index
                .iter()
                .map(|&i| {
                    r.get(i)
                        .and_then(|v| v.trim().parse::<f64>().ok())
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| at(&format!("row {} is not finite numbers", k + 2)))
                })
                .collect::<Result<Vec<f64>, String>>()
        });
        match parsed {
            Ok(values) => {
                for (column, v) in columns.iter_mut().zip(values) {
                    column.push(v);
                }
            }
            Err(_) if last_cut_short => {}
            Err(e) => return Err(e),
        }
    }
    Ok(columns)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::{run_scene, RunConfig};

    /// `re100-compact` in an 11 × 6 box at 4 particles per diameter, a probe at (3, 0.5).
    fn small_box(analysis_start: &str) -> Scene {
        Scene::load("re100-compact")
            .and_then(|s| {
                s.with_overrides(&[
                    "particles.spacing=0.25".into(),
                    "domain.x_min=-3.0".into(),
                    "domain.x_max=8.0".into(),
                    "domain.y_min=-3.0".into(),
                    "domain.y_max=3.0".into(),
                    "probes=[{x=3.0,y=0.5}]".into(),
                    format!("analysis.start={analysis_start}"),
                    "output.snapshots=[]".into(),
                ])
            })
            .unwrap()
    }

    fn temp_folder(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("karman-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    /// The spread of a figure over the runs that have it: sample standard deviation.
    #[test]
    fn a_spread_is_over_the_runs_that_have_the_figure() {
        let s = Spread::of([Some(1.0), None, Some(3.0), Some(2.0)].into_iter()).unwrap();
        assert_eq!(
            (s.runs, s.mean, s.std, s.min, s.max),
            (3, 2.0, 1.0, 1.0, 3.0)
        );
        let one = Spread::of([Some(0.5)].into_iter()).unwrap();
        assert_eq!((one.runs, one.std), (1, 0.0));
        assert_eq!(Spread::of([None, None].into_iter()), None);
    }

    /// Two runs of one scene with different reordering intervals: an ensemble whose scenes
    /// differ in that key alone, whose figures agree to round-off, and whose spread lies
    /// between its runs'.
    #[test]
    fn an_ensemble_of_run_folders_gives_each_run_and_the_spread() {
        let base = small_box("0.5");
        let folders: Vec<RunFolder> = [3, 25]
            .iter()
            .map(|interval| {
                let scene = base
                    .with_overrides(&[format!("solver.sort_interval={interval}")])
                    .unwrap();
                let dir = temp_folder(&format!("ensemble-{interval}"));
                let cfg = RunConfig {
                    out_dir: Some(dir.clone()),
                    t_end: Some(1.0),
                    ..RunConfig::default()
                };
                run_scene(&scene, &cfg, &mut |_| {}).expect("the run succeeds");
                RunFolder::read(&dir).unwrap()
            })
            .collect();
        let e = EnsembleAnalysis::of(&folders, None, None).unwrap();
        assert_eq!(e.runs.len(), 2);
        assert_eq!(e.scenes_differ_in, vec!["solver.sort_interval".to_string()]);
        let cd = e.spread.cd_mean.clone().unwrap();
        let (a, b) = (
            e.runs[0].figures.cd_mean.unwrap(),
            e.runs[1].figures.cd_mean.unwrap(),
        );
        assert_eq!(cd.runs, 2);
        assert_eq!((cd.min, cd.max), (a.min(b), a.max(b)));
        assert!(cd.min <= cd.mean && cd.mean <= cd.max);
        assert!(cd.std < 1e-9 * cd.mean.abs(), "{cd:?}");
        // Half a time unit holds no shedding period: no Strouhal number in either run.
        assert_eq!(e.spread.strouhal_lift, None);
        // The same window for all when given; a bad one is refused.
        let late = EnsembleAnalysis::of(&folders, Some(0.8), None).unwrap();
        assert!(late.runs.iter().all(|r| r.analysis_start == 0.8));
        assert!(EnsembleAnalysis::of(&folders, Some(2.0), None).is_err());
        assert!(EnsembleAnalysis::of(&[], None, None).is_err());
        for f in &folders {
            std::fs::remove_dir_all(&f.dir).unwrap();
        }
    }

    /// Over the run's own window the folder gives the summary's figures bitwise; another
    /// window gives its own; bad windows and folders are refused with their reason.
    #[test]
    fn a_run_folder_gives_back_its_summary_figures() {
        let scene = small_box("1.0");
        let dir = temp_folder("run-folder");
        let cfg = RunConfig {
            out_dir: Some(dir.clone()),
            t_end: Some(3.0),
            ..RunConfig::default()
        };
        let summary = run_scene(&scene, &cfg, &mut |_| {}).expect("the run succeeds");
        let folder = RunFolder::read(&dir).unwrap();
        assert_eq!(folder.t.len() as u64, summary.steps);
        let own = folder.analyse(None, None).unwrap();
        assert_eq!(own.analysis_start, 1.0);
        assert!(own.figures.cd_mean.is_some() && own.figures.cl_amplitude.is_some());
        // Two time units hold no three periods of any shedding: no Strouhal number.
        assert_eq!(own.figures.strouhal_lift, None);
        assert_eq!(own.figures.cd_mean, summary.cd_mean);
        assert_eq!(own.figures.cl_amplitude, summary.cl_amplitude);
        assert_eq!(own.figures.strouhal_probe, summary.strouhal_probe);
        assert_eq!(own.figures.strouhal_lift, summary.strouhal_lift);
        assert_eq!(
            own.figures.cl_high_frequency_ratio,
            summary.cl_high_frequency_ratio
        );
        let later = folder.analyse(Some(2.0), Some(2.5)).unwrap();
        assert_eq!(later.analysis_end, 2.5);
        assert!(later.samples < own.samples && later.samples > 0);
        assert_ne!(later.figures.cd_mean, own.figures.cd_mean);
        let err = folder.analyse(Some(2.5), Some(2.0)).unwrap_err();
        assert!(err.contains("empty"), "{err}");
        let err = folder.analyse(Some(f64::NAN), None).unwrap_err();
        assert!(err.contains("--start"), "{err}");
        let err = folder.analyse(Some(10.0), Some(20.0)).unwrap_err();
        assert!(err.contains("no steps"), "{err}");
        // A run killed while writing a row leaves it cut short: the rows before it are read.
        let forces = std::fs::read_to_string(dir.join("forces.csv")).unwrap();
        std::fs::write(dir.join("forces.csv"), format!("{forces}3.01e0,1.2")).unwrap();
        assert_eq!(RunFolder::read(&dir).unwrap().t.len(), folder.t.len());
        // A bad row inside the file is an error that names it.
        let mut lines: Vec<&str> = forces.lines().collect();
        lines[3] = "0.03,1,2,x,3";
        std::fs::write(dir.join("forces.csv"), lines.join("\n") + "\n").unwrap();
        let err = RunFolder::read(&dir).map(|_| ()).unwrap_err();
        assert!(err.contains("row 4"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
        let err = RunFolder::read(&dir).map(|_| ()).unwrap_err();
        assert!(err.contains("no run folder"), "{err}");
    }
}
