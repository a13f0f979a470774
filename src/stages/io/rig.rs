//! Reading a rig file (`datasets/rigs/*.toml`, docs/your_rig.md) for the stages that use one.

use std::path::{Path, PathBuf};

/// Reads a rig file as TOML; a `string = "path"` is replaced by that file's table (the path
/// relative to the rig file). Returns the document and the files read.
pub fn read_rig_document(path: &Path) -> Result<(toml::Value, Vec<PathBuf>), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
    let mut doc: toml::Value = toml::from_str(&text).map_err(|e| format!("invalid file `{}`: {e}", path.display()))?;
    let mut files = vec![path.to_path_buf()];
    if let Some(toml::Value::String(s)) = doc.get("string") {
        let p = path.parent().unwrap_or(Path::new(".")).join(s);
        let text = std::fs::read_to_string(&p)
            .map_err(|e| format!("`{}`: key `string`: cannot read `{}`: {e}", path.display(), p.display()))?;
        let table: toml::Value = toml::from_str(&text)
            .map_err(|e| format!("`{}`: key `string`: invalid file `{}`: {e}", path.display(), p.display()))?;
        if let Some(t) = doc.as_table_mut() {
            t.insert("string".into(), table);
        }
        files.push(p);
    }
    Ok((doc, files))
}
