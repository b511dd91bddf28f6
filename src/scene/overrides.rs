//! `--set key.path=value`: change one value of a scene before it is validated.

use super::SceneError;

/// Set `path = value` in a scene's TOML tree. The value is read as TOML (`3`, `1.5`, `true`,
/// `[1.0, 2.0]`, `"text"`); a bare word that is not TOML is taken as a string.
/// A number on the path indexes an array, from 0: `buffers.1.width=0.5` changes the second
/// buffer, `probes.0.x=5` the first probe, `cylinder.center.1=0.2` one coordinate; an index
/// past the array's end is an error that names the array's length.
/// Missing tables on the path are created, so that optional sections can be switched on;
/// whether the key exists at all is checked when the tree is read back into a `Scene`.
pub fn apply_override(root: &mut toml::Value, text: &str) -> Result<(), SceneError> {
    let (path, raw) = text.split_once('=').ok_or_else(|| {
        SceneError::new(text, "an override has the form key.path=value".to_string())
    })?;
    let path = path.trim();
    let raw = raw.trim();
    if path.is_empty() || path.split('.').any(|p| p.is_empty()) {
        return Err(SceneError::new(path, "empty key in override"));
    }
    let value = parse_value(raw);
    let mut node = root;
    let mut parts = path.split('.').peekable();
    while let Some(part) = parts.next() {
        let last = parts.peek().is_none();
        node = match node {
            toml::Value::Array(items) => {
                let len = items.len();
                let index = part.parse::<usize>().map_err(|_| {
                    SceneError::new(
                        path,
                        format!(
                            "`{part}` indexes an array: give a number from 0 to {len} (exclusive)"
                        ),
                    )
                })?;
                let item = items.get_mut(index).ok_or_else(|| {
                    SceneError::new(
                        path,
                        format!("index {index} is past the end of an array of {len}"),
                    )
                })?;
                if last {
                    *item = value;
                    return Ok(());
                }
                item
            }
            toml::Value::Table(table) => {
                if last {
                    table.insert(part.to_string(), value);
                    return Ok(());
                }
                let indexed = parts
                    .peek()
                    .is_some_and(|next| next.parse::<usize>().is_ok());
                if indexed && !table.contains_key(part) {
                    return Err(SceneError::new(
                        path,
                        format!(
                            "the scene has no `{part}` array to index: set the whole array, \
                             e.g. --set '{part}=[{{...}}]'"
                        ),
                    ));
                }
                table
                    .entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::map::Map::new()))
            }
            _ => {
                return Err(SceneError::new(
                    path,
                    format!("`{part}` is below a value that is not a table or an array"),
                ))
            }
        };
    }
    unreachable!("split always yields at least one part")
}

fn parse_value(raw: &str) -> toml::Value {
    #[derive(serde::Deserialize)]
    struct Holder {
        v: toml::Value,
    }
    match toml::from_str::<Holder>(&format!("v = {raw}")) {
        Ok(h) => h.v,
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_nested_values_with_toml_types() {
        let mut v: toml::Value = toml::from_str("[a]\nb = 1").unwrap();
        apply_override(&mut v, "a.b=2.5").unwrap();
        apply_override(&mut v, "a.c=[1, 2]").unwrap();
        apply_override(&mut v, "d.e=word").unwrap();
        assert_eq!(v["a"]["b"].as_float(), Some(2.5));
        assert_eq!(v["a"]["c"].as_array().unwrap().len(), 2);
        assert_eq!(v["d"]["e"].as_str(), Some("word"));
        assert!(apply_override(&mut v, "novalue").is_err());
        assert!(apply_override(&mut v, "a.b.c=1").is_err());
    }

    #[test]
    fn numbers_on_the_path_index_arrays() {
        let mut v: toml::Value =
            toml::from_str("c = [0.0, 0.0]\n[[b]]\nw = 1.0\n[[b]]\nw = 2.0").unwrap();
        apply_override(&mut v, "b.1.w=0.5").unwrap();
        apply_override(&mut v, "c.1=0.25").unwrap();
        assert_eq!(v["b"][0]["w"].as_float(), Some(1.0));
        assert_eq!(v["b"][1]["w"].as_float(), Some(0.5));
        assert_eq!(v["c"][1].as_float(), Some(0.25));
        let past = apply_override(&mut v, "b.2.w=1").unwrap_err().to_string();
        assert!(past.contains("past the end of an array of 2"), "{past}");
        let word = apply_override(&mut v, "b.first.w=1")
            .unwrap_err()
            .to_string();
        assert!(word.contains("indexes an array"), "{word}");
        let none = apply_override(&mut v, "p.0.x=1").unwrap_err().to_string();
        assert!(none.contains("no `p` array to index"), "{none}");
    }
}
