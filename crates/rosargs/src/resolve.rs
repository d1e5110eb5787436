//! Parameter resolution: the params files and `-p` rules applied in
//! command-line order, then every value checked against the declared table
//! (unknown names get a "did you mean").

use std::collections::BTreeMap;

use crate::{read_params_file, Assigned, Origin, ParamSource, ParamSpec, ParamValue, RosArgs, RosArgsError};

/// Final parameter values, each with where it came from.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ResolvedParams {
    /// Name → value and origin (every declared parameter is present).
    pub values: BTreeMap<String, Assigned>,
}

impl ResolvedParams {
    /// The value of a declared parameter.
    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.values.get(name).map(|a| &a.value)
    }

    /// Where a parameter's value came from.
    pub fn origin(&self, name: &str) -> Origin {
        self.values.get(name).map(|a| a.origin.clone()).unwrap_or(Origin::Default)
    }
}

/// Applies the params files and `-p` rules of `args` for node `fqn`
/// (`/ns/name`, with default name `default_name` for `node:` prefixes) over the
/// defaults of `table`, checking each against its spec.
pub fn resolve_params(args: &RosArgs, fqn: &str, table: &[ParamSpec]) -> Result<ResolvedParams, RosArgsError> {
    let node_name = fqn.rsplit('/').next().unwrap_or(fqn);
    let mut values: BTreeMap<String, Assigned> =
        table.iter().map(|s| (s.name.to_string(), Assigned { value: s.default.clone(), origin: Origin::Default })).collect();
    let mut apply = |name: &str, a: Assigned| -> Result<(), RosArgsError> {
        // `use_sim_time` is set by launch files for every node; this node runs on header stamps only.
        if name == "use_sim_time" {
            return match a.value {
                ParamValue::Bool(false) => Ok(()),
                _ => Err(RosArgsError::BadValue {
                    key: name.into(),
                    origin: a.origin,
                    reason: "this node uses header stamps only and does not support sim time; set it to false or leave it out".into(),
                }),
            };
        }
        let Some(spec) = table.iter().find(|s| s.name == name) else {
            return Err(RosArgsError::UnknownParam { key: name.to_string(), origin: a.origin, hint: did_you_mean(name, table) });
        };
        let value =
            spec.check(&a.value).map_err(|reason| RosArgsError::BadValue { key: name.to_string(), origin: a.origin.clone(), reason })?;
        values.insert(name.to_string(), Assigned { value, origin: a.origin });
        Ok(())
    };
    for src in &args.params {
        match src {
            ParamSource::File(f) => {
                for (name, a) in read_params_file(f, fqn)? {
                    apply(&name, a)?;
                }
            }
            ParamSource::Arg { node, name, value, raw } => {
                if node.as_deref().is_some_and(|n| n != node_name) {
                    continue;
                }
                apply(name, Assigned { value: value.clone(), origin: Origin::Arg(raw.clone()) })?;
            }
        }
    }
    Ok(ResolvedParams { values })
}

fn did_you_mean(name: &str, table: &[ParamSpec]) -> String {
    let leaf = name.rsplit('.').next().unwrap_or(name);
    let best = table
        .iter()
        .map(|s| (edit_distance(name, s.name).min(edit_distance(leaf, s.name.rsplit('.').next().unwrap_or(s.name)) + 1), s.name))
        .min();
    match best {
        Some((d, n)) if d <= 3 => format!("; did you mean `{n}`?"),
        _ => "; see config/params.yaml for the declared parameters".to_string(),
    }
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb)).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}
