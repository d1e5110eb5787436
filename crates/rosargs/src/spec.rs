//! The declared parameter table: the ROS parameter types ([`ParamKind`]) and
//! one declared parameter with its default, unit, meaning and limits
//! ([`ParamSpec`]), against which values are checked.

use crate::ParamValue;

/// ROS parameter types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// `bool`.
    Bool,
    /// `integer`.
    Int,
    /// `double`.
    Double,
    /// `string`.
    Str,
    /// `bool[]`.
    BoolArray,
    /// `integer[]`.
    IntArray,
    /// `double[]`.
    DoubleArray,
    /// `string[]`.
    StrArray,
}

impl ParamKind {
    /// True for the list types.
    pub fn is_array(self) -> bool {
        matches!(self, ParamKind::BoolArray | ParamKind::IntArray | ParamKind::DoubleArray | ParamKind::StrArray)
    }

    /// The ROS name of the type.
    pub fn name(self) -> &'static str {
        match self {
            ParamKind::Bool => "bool",
            ParamKind::Int => "integer",
            ParamKind::Double => "double",
            ParamKind::Str => "string",
            ParamKind::BoolArray => "bool array",
            ParamKind::IntArray => "integer array",
            ParamKind::DoubleArray => "double array",
            ParamKind::StrArray => "string array",
        }
    }
}

/// One declared parameter: name, type, default, unit, meaning and limits.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    /// Dotted name (`engine.max_outage_s`).
    pub name: &'static str,
    /// Its type.
    pub kind: ParamKind,
    /// Default value (of `kind`).
    pub default: ParamValue,
    /// Unit (`s`, `m/s`, `Pa`, or `""`).
    pub unit: &'static str,
    /// What it means.
    pub description: &'static str,
    /// Inclusive numeric range (per element for lists).
    pub range: Option<(f64, f64)>,
    /// Allowed strings, for enumerations.
    pub choices: &'static [&'static str],
    /// Exact list length, for lists.
    pub len: Option<usize>,
}

impl ParamSpec {
    /// Checks a value against this spec, coercing integers to doubles where a
    /// double is declared.
    pub fn check(&self, v: &ParamValue) -> Result<ParamValue, String> {
        let v = match (self.kind, v) {
            (ParamKind::Double, ParamValue::Int(i)) => ParamValue::Double(*i as f64),
            (ParamKind::DoubleArray, ParamValue::IntArray(a)) => ParamValue::DoubleArray(a.iter().map(|x| *x as f64).collect()),
            (ParamKind::StrArray, ParamValue::StrArray(_)) => v.clone(),
            // an empty YAML list `[]` parses as an empty string array
            (ParamKind::DoubleArray | ParamKind::IntArray | ParamKind::BoolArray, ParamValue::StrArray(a)) if a.is_empty() => {
                match self.kind {
                    ParamKind::DoubleArray => ParamValue::DoubleArray(vec![]),
                    ParamKind::IntArray => ParamValue::IntArray(vec![]),
                    _ => ParamValue::BoolArray(vec![]),
                }
            }
            (k, v) if k == v.kind() => v.clone(),
            (k, v) => return Err(format!("expected {}, got {} `{v}`", k.name(), v.kind().name())),
        };
        let nums: Vec<f64> = match &v {
            ParamValue::Int(i) => vec![*i as f64],
            ParamValue::Double(d) => vec![*d],
            ParamValue::IntArray(a) => a.iter().map(|x| *x as f64).collect(),
            ParamValue::DoubleArray(a) => a.clone(),
            _ => vec![],
        };
        if let Some((lo, hi)) = self.range {
            if let Some(x) = nums.iter().find(|x| !(x.is_finite() && **x >= lo && **x <= hi)) {
                let unit = if self.unit.is_empty() { String::new() } else { format!(" {}", self.unit) };
                return Err(format!("{x} is outside the allowed range [{lo}, {hi}]{unit}"));
            }
        }
        if let Some(n) = self.len {
            let found = match &v {
                ParamValue::BoolArray(a) => a.len(),
                ParamValue::IntArray(a) => a.len(),
                ParamValue::DoubleArray(a) => a.len(),
                ParamValue::StrArray(a) => a.len(),
                _ => n,
            };
            if found != n {
                return Err(format!("expected a list of {n} values, got {found}"));
            }
        }
        if !self.choices.is_empty() {
            if let ParamValue::Str(s) = &v {
                if !self.choices.contains(&s.as_str()) {
                    return Err(format!("`{s}` is not one of: {}", self.choices.join(", ")));
                }
            }
        }
        Ok(v)
    }
}
