//! [`ParamValue`]: a parameter value with the ROS parameter types, parsed
//! from YAML as rcl does, and printed back in the same syntax.

use std::fmt;

use crate::ParamKind;

/// A parameter value with the ROS parameter types.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// `bool`.
    Bool(bool),
    /// `integer` (i64).
    Int(i64),
    /// `double`.
    Double(f64),
    /// `string`.
    Str(String),
    /// `bool[]`.
    BoolArray(Vec<bool>),
    /// `integer[]`.
    IntArray(Vec<i64>),
    /// `double[]`.
    DoubleArray(Vec<f64>),
    /// `string[]`.
    StrArray(Vec<String>),
}

impl ParamValue {
    /// The type of this value.
    pub fn kind(&self) -> ParamKind {
        match self {
            ParamValue::Bool(_) => ParamKind::Bool,
            ParamValue::Int(_) => ParamKind::Int,
            ParamValue::Double(_) => ParamKind::Double,
            ParamValue::Str(_) => ParamKind::Str,
            ParamValue::BoolArray(_) => ParamKind::BoolArray,
            ParamValue::IntArray(_) => ParamKind::IntArray,
            ParamValue::DoubleArray(_) => ParamKind::DoubleArray,
            ParamValue::StrArray(_) => ParamKind::StrArray,
        }
    }

    /// Parses a YAML scalar or flow list (`-p` value syntax).
    pub fn from_yaml_str(s: &str) -> Result<ParamValue, String> {
        if s.trim().is_empty() {
            return Ok(ParamValue::Str(String::new()));
        }
        let v: serde_yaml::Value = serde_yaml::from_str(s).map_err(|e| format!("not a YAML value: {e}"))?;
        Self::from_yaml(&v).map_err(|e| format!("{e} (value `{s}`)"))
    }

    /// Converts a YAML value (scalar or list of one scalar type).
    pub fn from_yaml(v: &serde_yaml::Value) -> Result<ParamValue, String> {
        use serde_yaml::Value as Y;
        Ok(match v {
            Y::Bool(b) => ParamValue::Bool(*b),
            Y::Number(n) => match n.as_i64() {
                Some(i) => ParamValue::Int(i),
                None => ParamValue::Double(n.as_f64().ok_or("number out of range")?),
            },
            Y::String(s) => ParamValue::Str(s.clone()),
            Y::Null => return Err("empty value (null)".into()),
            Y::Sequence(items) => {
                let scalars: Vec<ParamValue> = items.iter().map(Self::from_yaml).collect::<Result<_, _>>()?;
                let kinds: Vec<ParamKind> = scalars.iter().map(|s| s.kind()).collect();
                if scalars.iter().any(|s| s.kind().is_array()) {
                    return Err("nested lists are not a ROS parameter type".into());
                }
                if kinds.iter().all(|k| *k == ParamKind::Bool) && !kinds.is_empty() {
                    ParamValue::BoolArray(
                        scalars.iter().filter_map(|s| if let ParamValue::Bool(b) = s { Some(*b) } else { None }).collect(),
                    )
                } else if kinds.iter().all(|k| *k == ParamKind::Int) && !kinds.is_empty() {
                    ParamValue::IntArray(scalars.iter().filter_map(|s| if let ParamValue::Int(i) = s { Some(*i) } else { None }).collect())
                } else if kinds.iter().all(|k| matches!(k, ParamKind::Int | ParamKind::Double)) && !kinds.is_empty() {
                    ParamValue::DoubleArray(scalars.iter().filter_map(|s| s.as_f64()).collect())
                } else if kinds.iter().all(|k| *k == ParamKind::Str) {
                    ParamValue::StrArray(
                        scalars.iter().filter_map(|s| if let ParamValue::Str(x) = s { Some(x.clone()) } else { None }).collect(),
                    )
                } else {
                    return Err("a list must hold one type (all bools, all numbers or all strings)".into());
                }
            }
            Y::Mapping(_) => return Err("a map is not a parameter value".into()),
            Y::Tagged(t) => return Self::from_yaml(&t.value),
        })
    }

    /// The value as f64 (integers and doubles).
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            ParamValue::Int(i) => Some(*i as f64),
            ParamValue::Double(d) => Some(*d),
            _ => None,
        }
    }

    /// The value as i64 (integers only).
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            ParamValue::Int(i) => Some(*i),
            _ => None,
        }
    }

    /// The value as bool.
    pub fn as_bool(&self) -> Option<bool> {
        match self {
            ParamValue::Bool(b) => Some(*b),
            _ => None,
        }
    }

    /// The value as a string slice.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            ParamValue::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The value as a list of f64 (integer or double arrays).
    pub fn as_f64_array(&self) -> Option<Vec<f64>> {
        match self {
            ParamValue::DoubleArray(v) => Some(v.clone()),
            ParamValue::IntArray(v) => Some(v.iter().map(|x| *x as f64).collect()),
            _ => None,
        }
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn list<T: fmt::Display>(f: &mut fmt::Formatter<'_>, v: &[T]) -> fmt::Result {
            write!(f, "[")?;
            for (i, x) in v.iter().enumerate() {
                if i > 0 {
                    write!(f, ", ")?;
                }
                write!(f, "{x}")?;
            }
            write!(f, "]")
        }
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Int(i) => write!(f, "{i}"),
            ParamValue::Double(d) => write!(f, "{d:?}"),
            ParamValue::Str(s) => write!(f, "\"{s}\""),
            ParamValue::BoolArray(v) => list(f, v),
            ParamValue::IntArray(v) => list(f, v),
            ParamValue::DoubleArray(v) => list(f, &v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>()),
            ParamValue::StrArray(v) => list(f, &v.iter().map(|x| format!("\"{x}\"")).collect::<Vec<_>>()),
        }
    }
}
