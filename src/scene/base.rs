//! `base = "NAME"` or `base = "FILE.toml"`: a scene that starts from another scene and
//! changes some of its values.
//!
//! The base (a built-in scene's name, or a file, relative to the including file's folder) is
//! read first, with its own `base` if it has one; then the scene's own keys are laid over it:
//! a table merges key by key, any other value (numbers, strings, arrays such as `buffers` or
//! `probes`) replaces the base's whole. A key can be changed or added, not removed. The
//! result is read and validated as one scene, so an unknown key or a bad value is named as in
//! a scene written out in full.

use super::{builtin, SceneError};
use std::path::{Path, PathBuf};

/// How many bases deep a scene may go before the chain is refused.
const MAX_DEPTH: usize = 16;

/// The scene's TOML tree with its base (if any) merged under it. `folder` is where a relative
/// base file is looked for; `chain` the files already being read (to refuse a cycle);
/// `default_name` the name given to a scene whose own text has none (a file's stem), before
/// the base's name could show through.
pub(super) fn resolve(
    text: &str,
    folder: &Path,
    chain: &mut Vec<PathBuf>,
    default_name: Option<String>,
) -> Result<toml::Table, SceneError> {
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| SceneError::new("", e.message().to_string()))?;
    if let (false, Some(name)) = (table.contains_key("name"), default_name) {
        table.insert("name".into(), toml::Value::String(name));
    }
    let Some(base) = table.remove("base") else {
        return Ok(table);
    };
    let toml::Value::String(base) = base else {
        return Err(SceneError::new(
            "base",
            "must be a built-in scene's name or the path of a .toml file, as a string",
        ));
    };
    if chain.len() >= MAX_DEPTH {
        return Err(SceneError::new(
            "base",
            format!("more than {MAX_DEPTH} bases deep (`{base}`)"),
        ));
    }
    let mut merged = match builtin::text(&base) {
        Some(text) => resolve(text, folder, chain, None)?,
        None => read_base_file(&base, folder, chain)?,
    };
    merge(&mut merged, table);
    Ok(merged)
}

/// Read the base file `name` (relative to `folder` unless absolute), refusing a cycle.
fn read_base_file(
    name: &str,
    folder: &Path,
    chain: &mut Vec<PathBuf>,
) -> Result<toml::Table, SceneError> {
    let path = folder.join(name);
    let Ok(canonical) = path.canonicalize() else {
        return Err(SceneError::new(
            "base",
            format!(
                "`{name}` is neither a built-in scene ({}) nor a file (looked for {})",
                builtin::NAMES.join(", "),
                std::path::absolute(&path).unwrap_or(path.clone()).display()
            ),
        ));
    };
    if let Some(first) = chain.iter().position(|p| *p == canonical) {
        let cycle: Vec<String> = chain[first..]
            .iter()
            .chain(std::iter::once(&canonical))
            .map(|p| p.display().to_string())
            .collect();
        return Err(SceneError::new(
            "base",
            format!("the bases form a cycle: {}", cycle.join(" → ")),
        ));
    }
    let text = std::fs::read_to_string(&canonical).map_err(|e| {
        SceneError::new("base", format!("cannot read {}: {e}", canonical.display()))
    })?;
    chain.push(canonical.clone());
    let parent = canonical.parent().unwrap_or(Path::new("."));
    let stem = canonical
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned());
    let table = resolve(&text, parent, chain, stem).map_err(|e| SceneError {
        key: e.key,
        message: format!("{} (in the base file {})", e.message, canonical.display()),
    })?;
    chain.pop();
    Ok(table)
}

/// Lay `over` onto `under`: tables merge key by key, every other value replaces.
fn merge(under: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (under.get_mut(&key), value) {
            (Some(toml::Value::Table(low)), toml::Value::Table(high)) => merge(low, high),
            (_, value) => {
                under.insert(key, value);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scene;

    fn folder() -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "karman-base-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_built_in_base_with_changes_is_the_built_in_scene_overridden() {
        let scene = Scene::from_toml(
            "base = \"seed\"\nname = \"seed-re200\"\n[fluid]\nre = 200.0\n[time]\nt_end = 50.0\n",
        )
        .unwrap();
        let expected = Scene::load("seed")
            .unwrap()
            .with_overrides(&[
                "name=\"seed-re200\"".into(),
                "fluid.re=200.0".into(),
                "time.t_end=50.0".into(),
            ])
            .unwrap();
        assert_eq!(scene, expected);
        // Without a name of its own, the scene keeps the base's.
        let unnamed = Scene::from_toml("base = \"seed\"\n[fluid]\nre = 200.0\n").unwrap();
        assert_eq!(unnamed.name, "seed");
    }

    #[test]
    fn arrays_replace_the_bases_whole_and_tables_merge() {
        let scene = Scene::from_toml(
            "base = \"seed\"\n[[probes]]\nx = 5.0\ny = 0.5\n[solver]\nshifting = 3.0\n",
        )
        .unwrap();
        let seed = Scene::load("seed").unwrap();
        assert_eq!(scene.probes.len(), 1);
        assert_eq!((scene.probes[0].x, scene.probes[0].y), (5.0, 0.5));
        assert_eq!(scene.solver.shifting, 3.0);
        // The solver's other values are the base's.
        assert_eq!(scene.solver.iterations, seed.solver.iterations);
        assert_eq!(scene.buffers, seed.buffers);
    }

    #[test]
    fn a_file_base_is_found_beside_the_including_file_and_names_default_to_the_file() {
        let dir = folder().join("chain");
        std::fs::create_dir_all(dir.join("cases")).unwrap();
        std::fs::write(
            dir.join("common.toml"),
            "base = \"re100-compact\"\nname = \"common\"\n[time]\nt_end = 7.0\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("cases/fine.toml"),
            "base = \"../common.toml\"\n[particles]\nspacing = 0.08\n",
        )
        .unwrap();
        let scene = Scene::from_file(&dir.join("cases/fine.toml")).unwrap();
        assert_eq!(scene.name, "fine");
        assert_eq!(scene.time.t_end, 7.0);
        assert_eq!(scene.particles.spacing, 0.08);
        assert_eq!(
            scene.fluid.re,
            Scene::load("re100-compact").unwrap().fluid.re
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_bases_are_named() {
        let dir = folder().join("bad");
        std::fs::create_dir_all(&dir).unwrap();
        let err = |text: &str| {
            std::fs::write(dir.join("case.toml"), text).unwrap();
            Scene::from_file(&dir.join("case.toml")).unwrap_err()
        };
        let e = err("base = \"no-such-scene\"\n");
        assert_eq!(e.key, "base");
        assert!(e.message.contains("neither a built-in scene"), "{e}");
        assert!(e.message.contains("no-such-scene"), "{e}");
        let e = err("base = 3\n");
        assert_eq!(e.key, "base");
        // A cycle through two files.
        std::fs::write(dir.join("other.toml"), "base = \"case.toml\"\n").unwrap();
        let e = err("base = \"other.toml\"\n");
        assert!(e.message.contains("cycle"), "{e}");
        // A scene that includes itself.
        let e = err("base = \"case.toml\"\n");
        assert!(e.message.contains("cycle"), "{e}");
        // An unknown key over a base is named as in a full scene.
        let e = err("base = \"seed\"\n[fluid]\nviscosity = 0.01\n");
        assert!(e.to_string().contains("viscosity"), "{e}");
        // A bad value over a base is validated as in a full scene.
        let e = err("base = \"seed\"\n[fluid]\nre = -5.0\n");
        assert_eq!(e.key, "fluid.re");
        // An error inside a base file says which file.
        std::fs::write(dir.join("broken.toml"), "base = \"seed\"\n[fluid\n").unwrap();
        let e = err("base = \"broken.toml\"\n");
        assert!(e.message.contains("broken.toml"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
