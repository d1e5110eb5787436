//! Typing one YAML scalar as serde_yaml 0.9 did (the parent module says why),
//! and writing a float back as it wrote one.

use saphyr_parser::{ScalarStyle, Tag};

use super::{Node, YamlError};

/// The prefix of the YAML core schema tags (`!!int` is `tag:yaml.org,2002:int`).
const CORE_TAG: &str = "tag:yaml.org,2002:";

/// The tag as one string: `!custom`, `tag:yaml.org,2002:int`, `!`.
pub(super) fn full_tag(t: &Tag) -> String {
    format!("{}{}", t.handle, t.suffix)
}

/// Types a scalar as serde_yaml 0.9 did: a local tag (`!x`) is kept around the
/// value typed as if untagged; the core tags `!!bool`, `!!int`, `!!float` and
/// `!!null` must parse as such (quoted or not); any other tag (`!!str`,
/// `!!binary`, ...) and any quoted or block scalar is a string.
pub(super) fn scalar(v: String, style: ScalarStyle, tag: Option<&Tag>, line: usize, column: usize) -> Result<Node, YamlError> {
    let plain = style == ScalarStyle::Plain;
    let range = |value: &str| YamlError::IntegerRange { value: value.to_string(), line, column };
    let Some(tag) = tag.map(full_tag) else {
        return if plain { untagged(&v).ok_or_else(|| range(&v)) } else { Ok(Node::Str(v)) };
    };
    if tag.starts_with('!') {
        let inner = if plain { untagged(&v).ok_or_else(|| range(&v))? } else { Node::Str(v) };
        return Ok(Node::Tagged(tag, Box::new(inner)));
    }
    let bad = |expected: &'static str, suffix: &str, value: &str| YamlError::BadTaggedScalar {
        value: value.to_string(),
        tag: suffix.to_string(),
        expected,
        line,
        column,
    };
    match tag.strip_prefix(CORE_TAG) {
        Some(s @ "bool") => parse_bool(&v).map(Node::Bool).ok_or_else(|| bad("a boolean", s, &v)),
        Some(s @ "int") => match parse_int(&v) {
            Some(Ok(n)) => Ok(n),
            Some(Err(())) => Err(range(&v)),
            None => Err(bad("an integer", s, &v)),
        },
        Some(s @ "float") => parse_f64(&v).map(Node::Float).ok_or_else(|| bad("a float", s, &v)),
        Some(s @ "null") => {
            if is_null(&v) {
                Ok(Node::Null)
            } else {
                Err(bad("null", s, &v))
            }
        }
        _ => Ok(Node::Str(v)),
    }
}

/// A plain untagged scalar: null, bool, integer, float or string. `None`: an
/// integer that fits 128 bits but not 64.
fn untagged(v: &str) -> Option<Node> {
    if v.is_empty() || is_null(v) {
        return Some(Node::Null);
    }
    if let Some(b) = parse_bool(v) {
        return Some(Node::Bool(b));
    }
    match parse_int(v) {
        Some(Ok(n)) => return Some(n),
        Some(Err(())) => return None,
        None => {}
    }
    if !digits_but_not_number(v) {
        if let Some(f) = parse_f64(v) {
            return Some(Node::Float(f));
        }
    }
    Some(Node::Str(v.to_string()))
}

fn is_null(v: &str) -> bool {
    matches!(v, "null" | "Null" | "NULL" | "~")
}

fn parse_bool(v: &str) -> Option<bool> {
    match v {
        "true" | "True" | "TRUE" => Some(true),
        "false" | "False" | "FALSE" => Some(false),
        _ => None,
    }
}

/// An integer (decimal, `0x`, `0o`, `0b`, signed): `Some(Ok)` in the 64-bit
/// range, `Some(Err)` in the 128-bit range only, `None` if not an integer.
fn parse_int(v: &str) -> Option<Result<Node, ()>> {
    if let Some(u) = parse_unsigned_int(v, u64::from_str_radix) {
        return Some(Ok(i64::try_from(u).map_or(Node::UInt(u), Node::Int)));
    }
    if let Some(i) = parse_negative_int(v, i64::from_str_radix) {
        return Some(Ok(Node::Int(i)));
    }
    if parse_unsigned_int(v, u128::from_str_radix).is_some() || parse_negative_int(v, i128::from_str_radix).is_some() {
        return Some(Err(()));
    }
    None
}

type FromStrRadix<T> = fn(&str, u32) -> Result<T, std::num::ParseIntError>;

fn parse_unsigned_int<T>(v: &str, from_str_radix: FromStrRadix<T>) -> Option<T> {
    let unpositive = v.strip_prefix('+').unwrap_or(v);
    for (prefix, radix) in [("0x", 16), ("0o", 8), ("0b", 2)] {
        if let Some(rest) = unpositive.strip_prefix(prefix) {
            if rest.starts_with(['+', '-']) {
                return None;
            }
            if let Ok(n) = from_str_radix(rest, radix) {
                return Some(n);
            }
        }
    }
    if unpositive.starts_with(['+', '-']) || digits_but_not_number(v) {
        return None;
    }
    from_str_radix(unpositive, 10).ok()
}

fn parse_negative_int<T>(v: &str, from_str_radix: FromStrRadix<T>) -> Option<T> {
    for (prefix, radix) in [("-0x", 16), ("-0o", 8), ("-0b", 2)] {
        if let Some(rest) = v.strip_prefix(prefix) {
            if let Ok(n) = from_str_radix(&format!("-{rest}"), radix) {
                return Some(n);
            }
        }
    }
    if digits_but_not_number(v) {
        return None;
    }
    from_str_radix(v, 10).ok()
}

/// A float: Rust's syntax, finite only, plus the YAML `.inf`, `-.inf`, `.nan`.
fn parse_f64(v: &str) -> Option<f64> {
    let unpositive = match v.strip_prefix('+') {
        Some(rest) if rest.starts_with(['+', '-']) => return None,
        Some(rest) => rest,
        None => v,
    };
    if matches!(unpositive, ".inf" | ".Inf" | ".INF") {
        return Some(f64::INFINITY);
    }
    if matches!(v, "-.inf" | "-.Inf" | "-.INF") {
        return Some(f64::NEG_INFINITY);
    }
    if matches!(v, ".nan" | ".NaN" | ".NAN") {
        return Some(f64::NAN);
    }
    unpositive.parse::<f64>().ok().filter(|f| f.is_finite())
}

/// Leading zeros followed by digits (`007`) are a string in YAML 1.2.
fn digits_but_not_number(v: &str) -> bool {
    let v = v.strip_prefix(['-', '+']).unwrap_or(v);
    v.len() > 1 && v.starts_with('0') && v[1..].bytes().all(|b| b.is_ascii_digit())
}

/// A float as serde_yaml printed it (ryu's layout): `1000.0`, `1.5`, `0.00005`,
/// `1e16`, `1.5e-7`, `.inf`, `.nan`.
pub(crate) fn format_float(f: f64) -> String {
    if f.is_nan() {
        return ".nan".into();
    }
    if f.is_infinite() {
        return if f < 0.0 { "-.inf".into() } else { ".inf".into() };
    }
    let sci = format!("{:e}", f.abs());
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i64 = exp.parse().unwrap_or(0);
    let digits: String = mantissa.chars().filter(char::is_ascii_digit).collect();
    let len = digits.len() as i64;
    // value = 0.DIGITS x 10^kk; the last digit has weight 10^k
    let kk = exp + 1;
    let k = kk - len;
    let sign = if f.is_sign_negative() { "-" } else { "" };
    let body = if (0..=16).contains(&kk) && k >= 0 {
        format!("{digits}{}.0", "0".repeat(k as usize))
    } else if 0 < kk && kk <= 16 {
        let (int, frac) = digits.split_at(kk as usize);
        format!("{int}.{frac}")
    } else if -5 < kk && kk <= 0 {
        format!("0.{}{digits}", "0".repeat((-kk) as usize))
    } else if len == 1 {
        format!("{digits}e{}", kk - 1)
    } else {
        let (first, rest) = digits.split_at(1);
        format!("{first}.{rest}e{}", kk - 1)
    };
    format!("{sign}{body}")
}
