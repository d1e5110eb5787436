//! [`ParamValue`]: a parameter value with the ROS parameter types, parsed
//! from YAML as rcl does, and printed back in the same syntax.

use std::fmt;

use crate::ParamKind;

pub(crate) mod yaml;

use yaml::Node;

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
        let v = yaml::load(s).map_err(|e| format!("not a YAML value: {e}"))?;
        Self::from_yaml(&v).map_err(|e| format!("{e} (value `{s}`)"))
    }

    /// Converts a loaded YAML value (scalar or list of one scalar type); a local
    /// tag (`!custom 5`) is looked through.
    pub(crate) fn from_yaml(v: &Node) -> Result<ParamValue, String> {
        use Node as Y;
        Ok(match v {
            Y::Bool(b) => ParamValue::Bool(*b),
            Y::Int(i) => ParamValue::Int(*i),
            // above i64::MAX: a double, as before
            Y::UInt(u) => ParamValue::Double(*u as f64),
            Y::Float(f) => ParamValue::Double(*f),
            Y::Str(s) => ParamValue::Str(s.clone()),
            Y::Null => return Err("empty value (null)".into()),
            Y::Seq(items) => {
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
            Y::Map(_) => return Err("a map is not a parameter value".into()),
            Y::Tagged(_, v) => return Self::from_yaml(v),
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

#[cfg(test)]
mod tests {
    //! YAML edge cases of `-p` values, pinned to what the serde_yaml 0.9 code gave
    //! before the switch to saphyr-parser (same values, errors stay errors).
    use super::ParamValue::{self, *};

    fn v(s: &str) -> ParamValue {
        ParamValue::from_yaml_str(s).unwrap_or_else(|e| panic!("`{s}`: {e}"))
    }

    fn err(s: &str) -> String {
        match ParamValue::from_yaml_str(s) {
            Err(e) => e,
            Ok(v) => panic!("`{s}` gave {v:?}, expected an error"),
        }
    }

    #[test]
    fn integers_and_doubles_are_typed_as_ros_types_them() {
        for (s, want) in [
            ("1", Int(1)),
            ("1000", Int(1000)),
            ("-1", Int(-1)),
            ("+1", Int(1)),
            ("0", Int(0)),
            ("-0", Int(0)),
            ("  5  ", Int(5)),
            ("1 # comment", Int(1)),
            ("1e3", Double(1000.0)),
            ("1E3", Double(1000.0)),
            ("1.0e3", Double(1000.0)),
            ("1e+3", Double(1000.0)),
            ("1e-3", Double(0.001)),
            ("1.5", Double(1.5)),
            ("-1.5", Double(-1.5)),
            ("+1.5", Double(1.5)),
            (".5", Double(0.5)),
            ("5.", Double(5.0)),
            ("-.5", Double(-0.5)),
            ("0.0", Double(0.0)),
            ("007.5", Double(7.5)),
            ("001e3", Double(1000.0)),
        ] {
            assert_eq!(v(s), want, "`{s}`");
        }
        assert!(matches!(v("-0.0"), Double(d) if d == 0.0 && d.is_sign_negative()));
    }

    #[test]
    fn hex_octal_binary_signs_and_leading_zeros() {
        for (s, want) in [
            ("0x1F", Int(31)),
            ("+0x1F", Int(31)),
            ("-0x1F", Int(-31)),
            ("0o17", Int(15)),
            ("-0o17", Int(-15)),
            ("0b101", Int(5)),
            ("-0b101", Int(-5)),
            // not numbers: upper-case prefix, leading zeros (YAML 1.2), underscores, double signs
            ("0X1F", Str("0X1F".into())),
            ("007", Str("007".into())),
            ("-007", Str("-007".into())),
            ("00", Str("00".into())),
            ("1_000", Str("1_000".into())),
            ("0x", Str("0x".into())),
            ("0x-1", Str("0x-1".into())),
            ("+-1", Str("+-1".into())),
            ("--1", Str("--1".into())),
            ("1e", Str("1e".into())),
        ] {
            assert_eq!(v(s), want, "`{s}`");
        }
    }

    #[test]
    fn infinities_nans_and_overflow() {
        for (s, want) in [(".inf", f64::INFINITY), ("+.inf", f64::INFINITY), (".Inf", f64::INFINITY), ("-.inf", f64::NEG_INFINITY)] {
            assert_eq!(v(s), Double(want), "`{s}`");
        }
        for s in [".nan", ".NaN", ".NAN"] {
            assert!(matches!(v(s), Double(d) if d.is_nan()), "`{s}`");
        }
        // the YAML spellings only: Rust's own and overflowing literals stay strings
        for s in ["nan", "NaN", "inf", "-inf", "infinity", "+.nan", "1e999", "-1e999"] {
            assert_eq!(v(s), Str(s.into()), "`{s}`");
        }
    }

    #[test]
    fn integers_beyond_i64() {
        assert_eq!(v("9223372036854775807"), Int(i64::MAX));
        assert_eq!(v("-9223372036854775808"), Int(i64::MIN));
        assert_eq!(v("-0x8000000000000000"), Int(i64::MIN));
        // u64 range beyond i64: a double
        assert_eq!(v("9223372036854775808"), Double(9.223372036854776e18));
        assert_eq!(v("18446744073709551615"), Double(1.8446744073709552e19));
        assert_eq!(v("0xFFFFFFFFFFFFFFFF"), Double(1.8446744073709552e19));
        // beyond u64 / i64 but within 128 bits: an error; beyond 128 bits: a double
        err("18446744073709551616");
        err("-9223372036854775809");
        err("340282366920938463463374607431768211455");
        assert_eq!(v("340282366920938463463374607431768211456"), Double(3.402823669209385e38));
    }

    #[test]
    fn booleans_are_the_yaml_1_2_spellings_only() {
        for (s, b) in [("true", true), ("True", true), ("TRUE", true), ("false", false), ("False", false), ("FALSE", false)] {
            assert_eq!(v(s), Bool(b), "`{s}`");
        }
        for s in ["tRue", "yes", "no", "on", "off", "y", "n", "Yes"] {
            assert_eq!(v(s), Str(s.into()), "`{s}`");
        }
    }

    #[test]
    fn null_is_an_error_and_an_empty_value_an_empty_string() {
        for s in ["~", "null", "Null", "NULL", "!!null ~", "#comment", "---", "-", "!custom ~", "&a"] {
            assert!(err(s).contains("empty value (null)"), "`{s}`: {}", err(s));
        }
        assert_eq!(v("nUll"), Str("nUll".into()));
        assert_eq!(v(""), Str(String::new()));
        assert_eq!(v("   "), Str(String::new()));
    }

    #[test]
    fn quoted_scalars_are_strings() {
        for (s, want) in [
            ("'5'", "5"),
            ("\"5\"", "5"),
            ("'true'", "true"),
            ("'~'", "~"),
            ("''", ""),
            ("\"\"", ""),
            ("'  '", "  "),
            ("'it''s'", "it's"),
            ("\"esc\\n\"", "esc\n"),
            ("\"\\u00e9\"", "é"),
            ("hello world", "hello world"),
            ("x:y", "x:y"),
            ("2001-12-14", "2001-12-14"),
            ("12:30", "12:30"),
            ("a\nb", "a b"),
            ("|\n  text", "text"),
            (">\n  folded", "folded"),
            ("|-\n  5", "5"),
        ] {
            assert_eq!(v(s), Str(want.into()), "`{s}`");
        }
    }

    #[test]
    fn tags() {
        for (s, want) in [
            ("!!str 5", Str("5".into())),
            ("!!int 5", Int(5)),
            ("!!int '5'", Int(5)),
            ("!!int 0x1F", Int(31)),
            ("!!float 5", Double(5.0)),
            ("!!float '5'", Double(5.0)),
            ("!!float 007", Double(7.0)),
            ("!!bool true", Bool(true)),
            ("!!bool 'true'", Bool(true)),
            ("!!binary aGVsbG8=", Str("aGVsbG8=".into())),
            ("!!timestamp 2001-12-14", Str("2001-12-14".into())),
            ("!<tag:yaml.org,2002:int> 5", Int(5)),
            ("!<tag:yaml.org,2002:str> 5", Str("5".into())),
            ("%TAG !e! tag:yaml.org,2002:\n---\n!e!int 5", Int(5)),
            // local tags are dropped, the value typed as if untagged
            ("!custom 5", Int(5)),
            ("!custom '5'", Str("5".into())),
            ("! 5", Int(5)),
            ("!foo [1, 2]", IntArray(vec![1, 2])),
            ("!!str [1]", IntArray(vec![1])),
            ("--- !!str\n5", Str("5".into())),
        ] {
            assert_eq!(v(s), want, "`{s}`");
        }
        for s in ["!!int abc", "!!int 1.5", "!!int 007", "!!float abc", "!!float 1e999", "!!bool yes", "!!null x", "!!null ''", "!!int"] {
            err(s);
        }
    }

    #[test]
    fn lists() {
        for (s, want) in [
            ("[1, 2]", IntArray(vec![1, 2])),
            ("[ 1 , 2 ]", IntArray(vec![1, 2])),
            ("[1, 2,]", IntArray(vec![1, 2])),
            ("- 1\n- 2", IntArray(vec![1, 2])),
            ("[-0x1F]", IntArray(vec![-31])),
            ("[1, 2.5]", DoubleArray(vec![1.0, 2.5])),
            ("[1e3, 1000]", DoubleArray(vec![1000.0, 1000.0])),
            ("[0x1, 1e3]", DoubleArray(vec![1.0, 1000.0])),
            ("[a, b]", StrArray(vec!["a".into(), "b".into()])),
            ("[\"a\", 'b', c]", StrArray(vec!["a".into(), "b".into(), "c".into()])),
            ("['1', '2']", StrArray(vec!["1".into(), "2".into()])),
            ("[007]", StrArray(vec!["007".into()])),
            ("[1e999]", StrArray(vec!["1e999".into()])),
            ("[true, false]", BoolArray(vec![true, false])),
            ("[]", StrArray(vec![])),
        ] {
            assert_eq!(v(s), want, "`{s}`");
        }
        for (s, why) in [
            ("[1, '2']", "one type"),
            ("[true, 1]", "one type"),
            ("[true, 'true']", "one type"),
            ("[a, 1]", "one type"),
            ("[[1]]", "nested lists"),
            ("[1, [2]]", "nested lists"),
            ("[[]]", "nested lists"),
            ("[~]", "empty value (null)"),
            ("[1, ~]", "empty value (null)"),
            ("[{a: 1}]", "a map"),
        ] {
            let e = err(s);
            assert!(e.contains(why) && e.contains(&format!("(value `{s}`)")), "`{s}`: {e}");
        }
    }

    #[test]
    fn anchors_and_aliases() {
        assert_eq!(v("&a 5"), Int(5));
        assert_eq!(v("[&a 1, *a]"), IntArray(vec![1, 1]));
        assert_eq!(v("[&a x, *a, *a]"), StrArray(vec!["x".into(); 3]));
        assert!(err("[&a [1], *a]").contains("nested lists"));
        // unknown and recursive aliases
        assert!(err("*a").starts_with("not a YAML value: "));
        assert!(err("[&a 1, *b]").starts_with("not a YAML value: "));
        assert!(err("&a [1, *a]").starts_with("not a YAML value: "));
        // an alias names the latest anchor of that name (serde_yaml 0.9 mixed up
        // anchor ids once a name was reused and gave [1, 2, 3, 3] here)
        assert_eq!(v("[&a 1, &a 2, &b 3, *a]"), IntArray(vec![1, 2, 3, 2]));
    }

    #[test]
    fn maps_documents_and_syntax_errors() {
        for s in ["{a: 1}", "a: 1", "{}", "!!map {a: 1}", "[a: 1]", "? a"] {
            assert!(err(s).contains("a map is not a parameter value"), "`{s}`: {}", err(s));
        }
        assert_eq!(v("--- 1"), Int(1));
        assert_eq!(v("1\n..."), Int(1));
        assert_eq!(v("%YAML 1.2\n---\n5"), Int(5));
        for s in ["1\n---\n2", "[1,", "a: b: c", "'unterminated", "{a: 1, a: 2}", "{1: a, 0x1: b}", "{a: 1, 'a': 2}", "@x", "*"] {
            assert!(err(s).starts_with("not a YAML value: "), "`{s}`: {}", err(s));
        }
        // YAML 1.2 ignores unknown directives (libyaml refused them)
        assert_eq!(v("%FOO bar\n---\n5"), Int(5));
    }
}
