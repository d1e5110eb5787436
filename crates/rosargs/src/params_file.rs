//! Params files: the YAML `ros__parameters` blocks that apply to a node,
//! flattened to dotted names, each value with its file and line.

use std::collections::BTreeMap;
use std::path::Path;

use crate::{node_key_matches, Origin, ParamValue, RosArgsError};

/// A parameter value with its origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Assigned {
    /// The value.
    pub value: ParamValue,
    /// Where it came from.
    pub origin: Origin,
}

/// Reads the parameters a file gives to the node `fqn` (`/ns/name`), flattened
/// to dotted names, in file order (later node blocks override earlier ones).
pub fn read_params_file(file: &Path, fqn: &str) -> Result<Vec<(String, Assigned)>, RosArgsError> {
    let text = std::fs::read_to_string(file).map_err(|e| RosArgsError::FileRead { file: file.to_path_buf(), reason: e.to_string() })?;
    params_from_yaml(&text, file, fqn)
}

/// Like [`read_params_file`] on text already read (`file` is for messages).
pub fn params_from_yaml(text: &str, file: &Path, fqn: &str) -> Result<Vec<(String, Assigned)>, RosArgsError> {
    use serde_yaml::Value as Y;
    let fmt_err = |reason: String| RosArgsError::FileFormat { file: file.to_path_buf(), reason };
    let doc: Y = serde_yaml::from_str(text).map_err(|e| fmt_err(format!("not valid YAML: {e}")))?;
    let lines = key_lines(text);
    let Y::Mapping(top) = doc else {
        return Err(fmt_err("expected a map of node names (e.g. `dvl_gapfill:` or `/**:`) at the top".into()));
    };
    let mut out = Vec::new();
    for (k, v) in top {
        let Some(node_key) = k.as_str() else {
            return Err(fmt_err(format!("top-level key {k:?} is not a node name")));
        };
        let Y::Mapping(inner) = v else {
            return Err(fmt_err(format!("`{node_key}:` must hold `ros__parameters:`")));
        };
        let mut params = None;
        for (ik, iv) in inner {
            match ik.as_str() {
                Some("ros__parameters") => params = Some(iv),
                other => {
                    return Err(fmt_err(format!(
                        "under `{node_key}:` only `ros__parameters:` is allowed, found `{}`",
                        other.unwrap_or("?")
                    )))
                }
            }
        }
        let Some(params) = params else {
            return Err(fmt_err(format!("`{node_key}:` has no `ros__parameters:`")));
        };
        if !node_key_matches(node_key, fqn) {
            continue;
        }
        let mut flat = Vec::new();
        flatten(&params, String::new(), &mut flat).map_err(|(key, reason)| fmt_err(format!("`{key}`: {reason}")))?;
        for (name, value) in flat {
            let line = lines.get(&(node_key.to_string(), name.clone())).copied();
            out.push((name, Assigned { value, origin: Origin::File { file: file.to_path_buf(), line } }));
        }
    }
    Ok(out)
}

fn flatten(v: &serde_yaml::Value, prefix: String, out: &mut Vec<(String, ParamValue)>) -> Result<(), (String, String)> {
    match v {
        serde_yaml::Value::Mapping(m) => {
            for (k, v) in m {
                let key = match k {
                    serde_yaml::Value::String(s) => s.clone(),
                    other => serde_yaml::to_string(other).unwrap_or_default().trim().to_string(),
                };
                let name = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
                flatten(v, name, out)?;
            }
            Ok(())
        }
        serde_yaml::Value::Null if prefix.is_empty() => Ok(()),
        other => {
            let pv = ParamValue::from_yaml(other).map_err(|e| (prefix.clone(), e))?;
            out.push((prefix, pv));
            Ok(())
        }
    }
}

/// Maps (node key, dotted parameter name) → 1-based line, from block-style YAML
/// (`key:` lines, indentation nesting). Flow maps and odd layouts just give no line.
fn key_lines(text: &str) -> BTreeMap<(String, String), usize> {
    let mut out = BTreeMap::new();
    let mut stack: Vec<(usize, String)> = Vec::new();
    for (ln, raw) in text.lines().enumerate() {
        let line = raw.split(" #").next().unwrap_or("");
        let trimmed = line.trim_start();
        if trimmed.is_empty() || trimmed.starts_with('#') || trimmed.starts_with('-') {
            continue;
        }
        let indent = line.len() - trimmed.len();
        let Some((key, _)) = trimmed.split_once(':') else {
            continue;
        };
        let key = key.trim().trim_matches(|c| c == '"' || c == '\'').to_string();
        while stack.last().is_some_and(|(i, _)| *i >= indent) {
            stack.pop();
        }
        stack.push((indent, key));
        if stack.len() >= 3 && stack[1].1 == "ros__parameters" {
            let name = stack[2..].iter().map(|(_, k)| k.as_str()).collect::<Vec<_>>().join(".");
            out.entry((stack[0].1.clone(), name)).or_insert(ln + 1);
        }
    }
    out
}
