//! An output folder that already holds a run. A folder must never mix two runs — an old
//! `summary.json` beside a new run's CSVs would pass for that run's figures, and old VTK
//! frames or pictures beyond the new run's for its fields — so a run into such a folder first
//! removes the earlier run's outputs, and only them: the files karman writes, by name; whatever
//! else the folder holds stays. The CLI refuses a folder that holds any of them unless told
//! `--overwrite`.

use std::io;
use std::path::{Path, PathBuf};

/// Files in the run folder that karman writes. `summary.json` comes first: a run cut off while
/// the outputs are removed then leaves no summary that could pass for the rest.
const FILES: [&str; 11] = [
    "summary.json",
    "scene.toml",
    "forces.csv",
    "solver.csv",
    "probes.csv",
    "mean_fields.csv",
    "mean_surface.csv",
    "forces.png",
    "vorticity_final.png",
    "vorticity_at_failure.png",
    "summary.json.tmp",
];

/// The earlier run's outputs in `dir`, in the order they are removed (empty when there are
/// none, or `dir` does not exist). A `dir` that is a file is an error: no run can go there.
pub fn outputs(dir: &Path) -> io::Result<Vec<PathBuf>> {
    if dir.exists() && !dir.is_dir() {
        return Err(io::Error::other("it exists and is not a folder"));
    }
    let mut found: Vec<PathBuf> = FILES
        .iter()
        .map(|name| dir.join(name))
        .filter(|p| p.is_file())
        .collect();
    found.extend(matching(dir, |name| {
        is_numbered(name, "vorticity_t", ".png")
    })?);
    let vtk = dir.join("vtk");
    found.extend(matching(&vtk, |name| {
        is_numbered(name, "particles_", ".vtu")
            || name == "particles.pvd"
            || name == "particles.pvd.tmp"
    })?);
    Ok(found)
}

/// What in `dir` a run would replace, said for a person: the earlier run (from its
/// `summary.json`), an unfinished one (a `solver.csv`, which every run writes from its start,
/// and no summary), or files of karman's names only (a `scene.toml` of the user's, say).
/// `None` when there is nothing.
pub fn describe(dir: &Path) -> io::Result<Option<String>> {
    let found = outputs(dir)?;
    if found.is_empty() {
        return Ok(None);
    }
    if let Some(summary) = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
    {
        return Ok(Some(format!(
            "an earlier run (`{}` to t = {}, {})",
            summary["scene"].as_str().unwrap_or("?"),
            summary["t_end"],
            summary["status"].as_str().unwrap_or("?")
        )));
    }
    if dir.join("solver.csv").is_file() {
        return Ok(Some(
            "an earlier run, unfinished or interrupted (it has no summary.json)".into(),
        ));
    }
    let names: Vec<String> = found
        .iter()
        .filter_map(|p| p.strip_prefix(dir).ok())
        .map(|p| p.display().to_string())
        .collect();
    Ok(Some(format!("files a run writes ({})", names.join(", "))))
}

/// Remove the earlier run's outputs from `dir` (and its `vtk` folder, if that is left empty);
/// returns how many files went.
pub fn remove(dir: &Path) -> io::Result<usize> {
    let files = outputs(dir)?;
    for f in &files {
        std::fs::remove_file(f)
            .map_err(|e| io::Error::new(e.kind(), format!("removing {}: {e}", f.display())))?;
    }
    let vtk = dir.join("vtk");
    if vtk.is_dir() && std::fs::read_dir(&vtk)?.next().is_none() {
        std::fs::remove_dir(&vtk)?;
    }
    Ok(files.len())
}

/// The files in `dir` whose names `keep` accepts, sorted (none if `dir` is not a folder).
fn matching(dir: &Path, keep: impl Fn(&str) -> bool) -> io::Result<Vec<PathBuf>> {
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let name = entry.file_name();
        if entry.file_type()?.is_file() && name.to_str().is_some_and(&keep) {
            found.push(entry.path());
        }
    }
    found.sort();
    Ok(found)
}

/// `prefix` + decimal digits + `suffix`, as karman numbers its frames and snapshot pictures.
fn is_numbered(name: &str, prefix: &str, suffix: &str) -> bool {
    name.strip_prefix(prefix)
        .and_then(|rest| rest.strip_suffix(suffix))
        .is_some_and(|digits| !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Only karman's own files go: a user's notes, a picture of their own and a VTK file
    /// karman does not name stay, and so does the `vtk` folder that still holds one.
    #[test]
    fn only_the_files_karman_writes_are_removed() {
        let dir = std::env::temp_dir().join(format!("karman-earlier-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("vtk")).unwrap();
        let ours = [
            "summary.json",
            "scene.toml",
            "forces.csv",
            "solver.csv",
            "probes.csv",
            "forces.png",
            "vorticity_final.png",
            "vorticity_t50.png",
            "vtk/particles.pvd",
            "vtk/particles_00000.vtu",
            "vtk/particles_00017.vtu",
        ];
        let theirs = [
            "notes.txt",
            "vorticity_tuned.png",
            "vorticity_t.png",
            "vtk/particles_mine.vtu",
        ];
        for f in ours.iter().chain(&theirs) {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        assert!(describe(&dir)
            .unwrap()
            .unwrap()
            .starts_with("an earlier run, unfinished"));
        let found = outputs(&dir).unwrap();
        assert_eq!(found.len(), ours.len());
        assert_eq!(found[0], dir.join("summary.json"));
        assert_eq!(remove(&dir).unwrap(), ours.len());
        for f in ours {
            assert!(!dir.join(f).exists(), "{f} was left");
        }
        for f in theirs {
            assert!(dir.join(f).is_file(), "{f} was removed");
        }
        assert_eq!(describe(&dir).unwrap(), None);
        // A scene file of the user's own by the name a run writes is named, not taken for a run.
        std::fs::write(dir.join("scene.toml"), "name = \"mine\"").unwrap();
        assert_eq!(
            describe(&dir).unwrap().unwrap(),
            "files a run writes (scene.toml)"
        );
        std::fs::remove_file(dir.join("scene.toml")).unwrap();
        // With the user's VTK file gone too, the emptied `vtk` folder goes with the frames.
        std::fs::remove_file(dir.join("vtk/particles_mine.vtu")).unwrap();
        std::fs::write(dir.join("vtk/particles_00000.vtu"), "x").unwrap();
        assert_eq!(remove(&dir).unwrap(), 1);
        assert!(!dir.join("vtk").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_file_is_no_folder() {
        let file = std::env::temp_dir().join(format!("karman-earlier-file-{}", std::process::id()));
        std::fs::write(&file, "keep me").unwrap();
        for err in [
            outputs(&file).unwrap_err(),
            describe(&file).unwrap_err(),
            remove(&file).unwrap_err(),
        ] {
            assert!(err.to_string().contains("is not a folder"), "{err}");
        }
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
        std::fs::remove_file(&file).unwrap();
    }

    #[test]
    fn a_missing_folder_holds_nothing() {
        let dir = std::env::temp_dir().join("karman-earlier-never-made");
        assert_eq!(describe(&dir).unwrap(), None);
        assert!(outputs(&dir).unwrap().is_empty());
        assert_eq!(remove(&dir).unwrap(), 0);
    }
}
