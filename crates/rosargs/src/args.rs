//! Parsing the `--ros-args` blocks of a command line into [`RosArgs`]:
//! remaps, node name and namespace, `-p` rules and params files, log levels
//! and the enclave, with node names and namespaces checked as rcl does.

use std::path::PathBuf;

use crate::{expand_name, ParamValue, RosArgsError};

/// A topic remap rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// Only for this node name (the `node:` prefix), if given.
    pub node: Option<String>,
    /// Name to match.
    pub from: String,
    /// Replacement.
    pub to: String,
}

/// One parameter assignment source, in command-line order.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamSource {
    /// `--params-file FILE`.
    File(PathBuf),
    /// `-p [node:]name:=value`.
    Arg {
        /// Only for this node name, if given.
        node: Option<String>,
        /// Parameter name.
        name: String,
        /// Parsed value.
        value: ParamValue,
        /// The rule as given (for messages).
        raw: String,
    },
}

/// A `--log-level` setting.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogLevel {
    /// Logger name, or `None` for the default level.
    pub logger: Option<String>,
    /// Level: `debug`, `info`, `warn`, `error`, `fatal`.
    pub level: String,
}

/// Everything found in the `--ros-args` blocks.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RosArgs {
    /// Topic remaps, in order.
    pub remaps: Vec<Remap>,
    /// `__node:=` (the last one applying to this node wins).
    pub node_name: Option<String>,
    /// `__ns:=`.
    pub namespace: Option<String>,
    /// Parameter files and `-p` rules, in order.
    pub params: Vec<ParamSource>,
    /// `--log-level` settings.
    pub log_levels: Vec<LogLevel>,
    /// `-e/--enclave`: the DDS Security enclave name (used only with `ROS_SECURITY_ENABLE=true`).
    pub enclave: Option<String>,
    /// Arguments outside `--ros-args` blocks (program name excluded).
    pub other: Vec<String>,
}

const LEVELS: [&str; 5] = ["debug", "info", "warn", "error", "fatal"];

impl RosArgs {
    /// Parses arguments (without the program name).
    pub fn parse<I, S>(args: I) -> Result<RosArgs, RosArgsError>
    where
        I: IntoIterator<Item = S>,
        S: AsRef<str>,
    {
        let args: Vec<String> = args.into_iter().map(|s| s.as_ref().to_string()).collect();
        let mut out = RosArgs::default();
        let mut in_ros = false;
        let mut i = 0;
        while i < args.len() {
            let a = args[i].as_str();
            i += 1;
            if a == "--ros-args" {
                in_ros = true;
                continue;
            }
            if !in_ros {
                out.other.push(a.to_string());
                continue;
            }
            if a == "--" {
                in_ros = false;
                continue;
            }
            let mut value = |flag: &str| -> Result<String, RosArgsError> {
                let v = args.get(i).cloned().ok_or_else(|| RosArgsError::MissingValue(flag.to_string()))?;
                i += 1;
                Ok(v)
            };
            match a {
                "-r" | "--remap" => {
                    let rule = value(a)?;
                    out.add_remap(&rule)?;
                }
                "-p" | "--param" => {
                    let rule = value(a)?;
                    let (lhs, rhs) = rule.split_once(":=").ok_or_else(|| RosArgsError::BadParamRule(rule.clone()))?;
                    let (node, name) = split_node_prefix(lhs);
                    if name.is_empty() {
                        return Err(RosArgsError::BadParamRule(rule.clone()));
                    }
                    let value = ParamValue::from_yaml_str(rhs).map_err(|_| RosArgsError::BadParamRule(rule.clone()))?;
                    out.params.push(ParamSource::Arg { node, name: name.to_string(), value, raw: rule.clone() });
                }
                "--params-file" => {
                    let f = value(a)?;
                    out.params.push(ParamSource::File(PathBuf::from(f)));
                }
                "--log-level" => {
                    let v = value(a)?;
                    let (logger, level) = match v.split_once(":=") {
                        Some((l, lv)) => (Some(l.to_string()), lv.to_string()),
                        None => (None, v.clone()),
                    };
                    let level = level.to_ascii_lowercase();
                    if !LEVELS.contains(&level.as_str()) {
                        return Err(RosArgsError::BadLogLevel(v));
                    }
                    out.log_levels.push(LogLevel { logger, level });
                }
                "-e" | "--enclave" => {
                    out.enclave = Some(value(a)?);
                }
                "--log-config-file" | "--log-file-name" => {
                    value(a)?;
                }
                "--enable-rosout-logs"
                | "--disable-rosout-logs"
                | "--enable-stdout-logs"
                | "--disable-stdout-logs"
                | "--enable-external-lib-logs"
                | "--disable-external-lib-logs" => {}
                other => return Err(RosArgsError::UnknownFlag(other.to_string())),
            }
        }
        Ok(out)
    }

    fn add_remap(&mut self, rule: &str) -> Result<(), RosArgsError> {
        let (lhs, to) = rule.split_once(":=").ok_or_else(|| RosArgsError::BadRemap(rule.to_string()))?;
        let (node, from) = split_node_prefix(lhs);
        if from.is_empty() || to.is_empty() {
            return Err(RosArgsError::BadRemap(rule.to_string()));
        }
        match from {
            "__node" | "__name" => {
                check_node_name(to)?;
                self.remaps.push(Remap { node, from: "__node".into(), to: to.to_string() });
            }
            "__ns" => {
                check_namespace(to)?;
                self.remaps.push(Remap { node, from: "__ns".into(), to: to.to_string() });
            }
            _ => self.remaps.push(Remap { node, from: from.to_string(), to: to.to_string() }),
        }
        self.refresh_names(None);
        Ok(())
    }

    /// Recomputes `node_name`/`namespace` from the `__node`/`__ns` rules that
    /// apply to a node whose default name is `default_name` (all un-prefixed
    /// rules when `None`).
    fn refresh_names(&mut self, default_name: Option<&str>) {
        let applies = |r: &Remap| match (&r.node, default_name) {
            (None, _) => true,
            (Some(n), Some(d)) => n == d,
            (Some(_), None) => false,
        };
        self.node_name = self.remaps.iter().rev().find(|r| r.from == "__node" && applies(r)).map(|r| r.to.clone());
        self.namespace = self.remaps.iter().rev().find(|r| r.from == "__ns" && applies(r)).map(|r| r.to.clone());
    }

    /// The node's final name and namespace given its defaults (`__node` and
    /// `__ns` rules, including those prefixed with the default node name).
    pub fn node_identity(&self, default_name: &str, default_ns: &str) -> (String, String) {
        let mut me = self.clone();
        me.refresh_names(Some(default_name));
        let ns = me.namespace.unwrap_or_else(|| default_ns.to_string());
        let ns = if ns.starts_with('/') { ns } else { format!("/{ns}") };
        (me.node_name.unwrap_or_else(|| default_name.to_string()), ns)
    }

    /// Applies the topic remaps to `topic` for node `node_name` in namespace
    /// `ns`. Names are compared fully expanded (relative names are prefixed with
    /// the namespace, `~` with the node's name); the result is expanded too.
    pub fn remap_topic(&self, topic: &str, node_name: &str, ns: &str) -> String {
        let expanded = expand_name(topic, node_name, ns);
        for r in &self.remaps {
            if r.from.starts_with("__") {
                continue;
            }
            if let Some(n) = &r.node {
                if n != node_name {
                    continue;
                }
            }
            if expand_name(&r.from, node_name, ns) == expanded {
                return expand_name(&r.to, node_name, ns);
            }
        }
        expanded
    }

    /// The default log level (`--log-level LEVEL` without a logger), if given.
    pub fn default_log_level(&self) -> Option<&str> {
        self.log_levels.iter().rev().find(|l| l.logger.is_none()).map(|l| l.level.as_str())
    }
}

fn split_node_prefix(lhs: &str) -> (Option<String>, &str) {
    // `node:name` — a single colon (not part of `:=`, already split off).
    match lhs.split_once(':') {
        Some((n, rest)) if !n.is_empty() && !n.contains('/') => (Some(n.to_string()), rest),
        _ => (None, lhs),
    }
}

fn check_node_name(s: &str) -> Result<(), RosArgsError> {
    let bad = |why: &str| Err(RosArgsError::BadName { what: "node name", value: s.to_string(), why: why.to_string() });
    if s.is_empty() {
        return bad("empty");
    }
    if s.starts_with(|c: char| c.is_ascii_digit()) {
        return bad("must not start with a digit");
    }
    if !s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return bad("only letters, digits and `_` are allowed");
    }
    Ok(())
}

fn check_namespace(s: &str) -> Result<(), RosArgsError> {
    let bad = |why: &str| Err(RosArgsError::BadName { what: "namespace", value: s.to_string(), why: why.to_string() });
    let body = s.strip_prefix('/').unwrap_or(s);
    if body.is_empty() {
        return Ok(());
    }
    if body.ends_with('/') || body.contains("//") {
        return bad("no trailing or repeated `/`");
    }
    for tok in body.split('/') {
        if tok.starts_with(|c: char| c.is_ascii_digit()) || !tok.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return bad("each part must be letters, digits and `_`, not starting with a digit");
        }
    }
    Ok(())
}
