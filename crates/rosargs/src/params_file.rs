//! Params files: the YAML `ros__parameters` blocks that apply to a node,
//! flattened to dotted names, each value with its file and line.

use std::collections::BTreeMap;
use std::path::Path;

use crate::value::yaml::{self, Node};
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
    let fmt_err = |reason: String| RosArgsError::FileFormat { file: file.to_path_buf(), reason };
    let doc = yaml::load(text).map_err(|e| fmt_err(format!("not valid YAML: {e}")))?;
    let lines = key_lines(text);
    let Node::Map(top) = doc else {
        return Err(fmt_err("expected a map of node names (e.g. `dvl_gapfill:` or `/**:`) at the top".into()));
    };
    let mut out = Vec::new();
    for (k, v) in top {
        let Some(node_key) = k.as_str() else {
            return Err(fmt_err(format!("top-level key {} is not a node name", k.debug_text())));
        };
        let Node::Map(inner) = v else {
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

/// Nested (untagged) maps become dotted names; a key that is not a string is
/// named by its YAML text (`1`, `true`, `1000.0`).
fn flatten(v: &Node, prefix: String, out: &mut Vec<(String, ParamValue)>) -> Result<(), (String, String)> {
    match v {
        Node::Map(m) => {
            for (k, v) in m {
                let key = match k {
                    Node::Str(s) => s.clone(),
                    other => other.to_yaml_text(),
                };
                let name = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
                flatten(v, name, out)?;
            }
            Ok(())
        }
        Node::Null if prefix.is_empty() => Ok(()),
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

#[cfg(test)]
mod tests {
    //! YAML edge cases of params files, pinned to what the serde_yaml 0.9 code gave
    //! before the switch to saphyr-parser: the same values and lines, and errors
    //! that stay `FileFormat` errors naming the file (and the key where there is one).
    use super::*;
    use crate::ParamValue::*;

    const F: &str = "dir/p.yaml";

    fn ok(text: &str) -> Vec<(String, ParamValue, Option<usize>)> {
        params_from_yaml(text, Path::new(F), "/n")
            .unwrap_or_else(|e| panic!("{text:?}: {e}"))
            .into_iter()
            .map(|(k, a)| match a.origin {
                Origin::File { file, line } => {
                    assert_eq!(file, Path::new(F));
                    (k, a.value, line)
                }
                other => panic!("{other:?}"),
            })
            .collect()
    }

    fn err(text: &str) -> String {
        match params_from_yaml(text, Path::new(F), "/n") {
            Err(e @ RosArgsError::FileFormat { .. }) => {
                let msg = e.to_string();
                assert!(msg.starts_with(&format!("parameters file {F}: ")), "{msg}");
                msg
            }
            other => panic!("{text:?}: expected a FileFormat error, got {other:?}"),
        }
    }

    fn params(body: &str) -> String {
        format!("n:\n  ros__parameters:\n{body}")
    }

    fn one(k: &str, v: ParamValue, line: usize) -> (String, ParamValue, Option<usize>) {
        (k.to_string(), v, Some(line))
    }

    #[test]
    fn scalar_types_in_a_file() {
        let text = params(concat!(
            "    a: 1\n    b: 1.0\n    c: 1e3\n    d: '5'\n    e: \"5\"\n    f: true\n    g: True\n    h: yes\n",
            "    i: 0x1F\n    j: -0x1F\n    k: 0o17\n    l: 0b101\n    m: 007\n    o: +1\n    p: .inf\n    q: -.inf\n",
            "    s: 1e999\n    t: 18446744073709551615\n    u: nan\n    v: x # comment\n    w: 'x # no comment'\n    x: x#y\n",
            "    y: |\n      multi\n      line\n    z: >\n      folded\n      text\n",
        ));
        assert_eq!(
            ok(&text),
            vec![
                one("a", Int(1), 3),
                one("b", Double(1.0), 4),
                one("c", Double(1000.0), 5),
                one("d", Str("5".into()), 6),
                one("e", Str("5".into()), 7),
                one("f", Bool(true), 8),
                one("g", Bool(true), 9),
                one("h", Str("yes".into()), 10),
                one("i", Int(31), 11),
                one("j", Int(-31), 12),
                one("k", Int(15), 13),
                one("l", Int(5), 14),
                one("m", Str("007".into()), 15),
                one("o", Int(1), 16),
                one("p", Double(f64::INFINITY), 17),
                one("q", Double(f64::NEG_INFINITY), 18),
                one("s", Str("1e999".into()), 19),
                one("t", Double(1.8446744073709552e19), 20),
                one("u", Str("nan".into()), 21),
                one("v", Str("x".into()), 22),
                one("w", Str("x # no comment".into()), 23),
                one("x", Str("x#y".into()), 24),
                one("y", Str("multi\nline\n".into()), 25),
                one("z", Str("folded text\n".into()), 28),
            ]
        );
        let nan = ok(&params("    r: .nan\n"));
        assert!(matches!(nan[0].1, Double(d) if d.is_nan()));
    }

    #[test]
    fn lists_in_a_file() {
        let text = params("    a: [1, 2]\n    b: [1, 2.5]\n    c: [a, b]\n    d: [true, false]\n    e: []\n    f:\n      - 1\n      - 2\n    g:\n      - x\n      - 'y'\n");
        assert_eq!(
            ok(&text),
            vec![
                one("a", IntArray(vec![1, 2]), 3),
                one("b", DoubleArray(vec![1.0, 2.5]), 4),
                one("c", StrArray(vec!["a".into(), "b".into()]), 5),
                one("d", BoolArray(vec![true, false]), 6),
                one("e", StrArray(vec![]), 7),
                one("f", IntArray(vec![1, 2]), 8),
                one("g", StrArray(vec!["x".into(), "y".into()]), 11),
            ]
        );
        for (body, why) in [
            ("    a: [[1, 2], [3]]\n", "`a`: nested lists are not a ROS parameter type"),
            ("    a:\n      - - 1\n        - 2\n", "`a`: nested lists are not a ROS parameter type"),
            ("    a: [[]]\n", "`a`: nested lists are not a ROS parameter type"),
            ("    a: [1, a]\n", "`a`: a list must hold one type"),
            ("    a: [~]\n", "`a`: empty value (null)"),
            ("    a: [{b: 1}]\n", "`a`: a map is not a parameter value"),
        ] {
            let e = err(&params(body));
            assert!(e.contains(why), "{body:?}: {e}");
        }
    }

    #[test]
    fn nulls_and_empty_maps() {
        assert_eq!(ok(&params("")), vec![]);
        assert_eq!(ok("n:\n  ros__parameters: ~\n"), vec![]);
        assert_eq!(ok(&params("    a: {}\n")), vec![]);
        assert!(err(&params("    a:\n")).ends_with("`a`: empty value (null)"));
        assert!(err(&params("    a: ~\n")).ends_with("`a`: empty value (null)"));
        assert!(err(&params("    a: null\n")).ends_with("`a`: empty value (null)"));
        assert!(err(&params("    a:\n      b:\n")).ends_with("`a.b`: empty value (null)"));
        // blocks of other nodes are not checked beyond their shape
        assert_eq!(ok("other:\n  ros__parameters:\n    a: {}\n    b: ~\n    c: [1, [2]]\n"), vec![]);
    }

    #[test]
    fn anchors_and_aliases_copy_values() {
        let text = params("    base: &b\n      x: 1\n      y: 2.5\n    copy: *b\n    v: &v 5\n    w: *v\n    l: &l [1, 2]\n    m: *l\n");
        assert_eq!(
            ok(&text),
            vec![
                one("base.x", Int(1), 4),
                one("base.y", Double(2.5), 5),
                // the copied keys are not written in the file: no line
                ("copy.x".into(), Int(1), None),
                ("copy.y".into(), Double(2.5), None),
                one("v", Int(5), 7),
                one("w", Int(5), 8),
                one("l", IntArray(vec![1, 2]), 9),
                one("m", IntArray(vec![1, 2]), 10),
            ]
        );
        // an alias as a key, and an anchored node block
        assert_eq!(ok(&params("    a: &x 1\n    *x : 2\n")), vec![one("a", Int(1), 3), ("1".into(), Int(2), None)]);
        // YAML 1.2: `:` may be part of an alias name, so `*x: 2` names an anchor `x:`
        // (unknown here); libyaml stopped the name at the `:`
        assert!(err(&params("    a: &x 1\n    *x: 2\n")).contains(": not valid YAML: "));
        assert_eq!(ok("n: &n\n  ros__parameters:\n    a: 1\nm: *n\n"), vec![one("a", Int(1), 3)]);
        for text in [
            params("    a: *nope\n"),
            params("    a: &a [1, *a]\n"),
            params("    a: &a {b: *a}\n"),
            "other:\n  ros__parameters:\n    a: *nope\n".into(),
        ] {
            assert!(err(&text).contains(": not valid YAML: "), "{text:?}");
        }
        // billion laughs: the expansion is bounded
        let mut bomb = params("    a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n");
        for i in 1..9 {
            bomb.push_str(&format!("    a{i}: &a{i} [{}]\n", vec![format!("*a{}", i - 1); 10].join(", ")));
        }
        assert!(err(&bomb).contains(": not valid YAML: "));
    }

    #[test]
    fn merge_keys_are_ordinary_keys() {
        // serde_yaml 0.9 (like rcl) does not apply `<<` merges: `<<` is a key like
        // any other, so the merged names are `merged.<<.x`, which no node declares
        let text = params("    base: &b\n      x: 1\n    merged:\n      <<: *b\n      y: 2\n");
        assert_eq!(ok(&text), vec![one("base.x", Int(1), 4), ("merged.<<.x".into(), Int(1), None), one("merged.y", Int(2), 7)]);
        assert_eq!(ok(&params("    <<: {x: 1}\n")), vec![("<<.x".into(), Int(1), None)]);
        assert!(err(&params("    merged:\n      <<: [{x: 1}, {y: 2}]\n")).ends_with("`merged.<<`: a map is not a parameter value"));
        // as the node sees it: an unknown parameter naming the key and the file
        let spec = crate::ParamSpec {
            name: "merged.x",
            kind: crate::ParamKind::Int,
            default: Int(0),
            unit: "",
            description: "",
            range: None,
            choices: &[],
            len: None,
        };
        let dir = std::env::temp_dir().join(format!("rosargs_merge_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let f = dir.join("p.yaml");
        std::fs::write(&f, params("    merged:\n      <<: {x: 1}\n")).expect("write");
        let ra = crate::RosArgs::parse(["--ros-args", "--params-file", f.to_str().expect("utf-8")]).expect("args");
        let e = crate::resolve_params(&ra, "/n", &[spec]).expect_err("unknown");
        std::fs::remove_dir_all(&dir).ok();
        assert!(matches!(&e, RosArgsError::UnknownParam { key, .. } if key == "merged.<<.x"), "{e}");
        assert!(e.to_string().contains("p.yaml"), "{e}");
    }

    #[test]
    fn duplicate_keys_are_errors() {
        for text in [
            params("    a: 1\n    a: 2\n"),
            params("    a: 1\n    'a': 2\n"),
            params("    1: 1\n    0x1: 2\n"),
            "n:\n  ros__parameters:\n    a: 1\nn:\n  ros__parameters:\n    b: 2\n".into(),
            "n:\n  ros__parameters:\n    a: 1\n  ros__parameters:\n    b: 2\n".into(),
            "&x n:\n  ros__parameters:\n    a: 1\n*x :\n  ros__parameters:\n    a: 2\n".into(),
        ] {
            assert!(err(&text).contains(": not valid YAML: "), "{text:?}");
        }
        // the same dotted name twice, written differently, is not a YAML duplicate (later wins)
        assert_eq!(ok(&params("    a:\n      b: 1\n    a.b: 2\n")), vec![one("a.b", Int(1), 4), one("a.b", Int(2), 4)]);
    }

    #[test]
    fn documents() {
        let want = vec![one("a", Int(1), 4)];
        assert_eq!(ok("---\nn:\n  ros__parameters:\n    a: 1\n...\n"), want);
        assert_eq!(ok("%YAML 1.2\n---\nn:\n  ros__parameters:\n    a: 1\n"), vec![one("a", Int(1), 5)]);
        assert_eq!(ok(&params("    a: 1\n...\n# trailing comment\n")), vec![one("a", Int(1), 3)]);
        assert_eq!(ok("n:\r\n  ros__parameters:\r\n    a: 1\r\n"), vec![one("a", Int(1), 3)]);
        assert_eq!(ok("\u{feff}n:\n  ros__parameters:\n    a: 1\n")[0].1, Int(1));
        assert_eq!(ok("{n: {ros__parameters: {a: 1, b: {c: 2}}}}\n"), vec![("a".into(), Int(1), None), ("b.c".into(), Int(2), None)]);
        for text in
            [params("    a: 1\n---\nm:\n  ros__parameters:\n    a: 2\n"), params("    a: 1\n---\n"), params("    a: 1\n...\n---\nx: 1\n")]
        {
            assert!(err(&text).contains(": not valid YAML: "), "{text:?}");
        }
        for text in ["", "# only a comment\n", "---\n", "~\n", "just a string", "[1, 2]\n", "!tag\nn:\n  ros__parameters:\n    a: 1\n"] {
            assert!(err(text).ends_with("expected a map of node names (e.g. `dvl_gapfill:` or `/**:`) at the top"), "{text:?}");
        }
    }

    #[test]
    fn syntax_errors_name_the_file() {
        for text in [
            "n: [1\n".to_string(),
            params("    a: 1\n   b: 2\n"),
            params("    a: [1, 2\n"),
            params("    a: @x\n"),
            params("    a: !!int abc\n"),
            params("    u: 340282366920938463463374607431768211455\n"),
        ] {
            assert!(err(&text).contains(": not valid YAML: "), "{text:?}");
        }
    }

    #[test]
    fn nesting_is_limited_to_128_levels() {
        // n (1) and ros__parameters (2) and 126 more maps: fine; one more is an error
        let nested = |d: usize| params(&format!("    {}1{}\n", "{a: ".repeat(d).trim_start_matches('{'), "}".repeat(d - 1)));
        let deep = ok(&nested(126));
        assert_eq!(deep, vec![(vec!["a"; 126].join("."), Int(1), None)]);
        assert!(err(&nested(127)).contains(": not valid YAML: "));
        let seqs = |d: usize| format!("{}1", "- ".repeat(d));
        assert!(err(&seqs(128)).ends_with("at the top"));
        assert!(err(&seqs(129)).contains(": not valid YAML: "));
        assert!(err(&seqs(5000)).contains(": not valid YAML: "));
        assert!(err(&format!("{}1{}", "[".repeat(5000), "]".repeat(5000))).contains(": not valid YAML: "));
    }

    #[test]
    fn node_keys_and_shapes() {
        assert_eq!(ok("'n':\n  ros__parameters:\n    a: 1\n"), vec![one("a", Int(1), 3)]);
        assert_eq!(ok("\"/**\":\n  ros__parameters:\n    a: 1\n"), vec![one("a", Int(1), 3)]);
        assert_eq!(ok("!tag n:\n  ros__parameters:\n    a: 1\n"), vec![("a".into(), Int(1), None)]);
        assert_eq!(ok("!!map\nn:\n  ros__parameters:\n    a: 1\n"), vec![one("a", Int(1), 4)]);
        for (text, why) in [
            ("1:\n  ros__parameters:\n    a: 1\n", "top-level key Number(1) is not a node name"),
            ("true:\n  ros__parameters:\n    a: 1\n", "top-level key Bool(true) is not a node name"),
            ("~:\n  ros__parameters:\n    a: 1\n", "top-level key Null is not a node name"),
            ("1.5:\n  ros__parameters:\n    a: 1\n", "top-level key Number(1.5) is not a node name"),
            ("1e3:\n  ros__parameters:\n    a: 1\n", "top-level key Number(1000.0) is not a node name"),
            ("[1, 2]:\n  ros__parameters:\n    a: 1\n", "top-level key Sequence [Number(1), Number(2)] is not a node name"),
            ("n:\n", "`n:` must hold `ros__parameters:`"),
            ("n: 5\n", "`n:` must hold `ros__parameters:`"),
            ("n: !tag\n  ros__parameters:\n    a: 1\n", "`n:` must hold `ros__parameters:`"),
            ("n:\n  params:\n    a: 1\n", "under `n:` only `ros__parameters:` is allowed, found `params`"),
            ("n:\n  ros__parameters:\n    a: 1\n  other: 2\n", "under `n:` only `ros__parameters:` is allowed, found `other`"),
            ("n:\n  1: 2\n", "under `n:` only `ros__parameters:` is allowed, found `?`"),
            ("other:\n  params:\n    a: 1\n", "under `other:` only `ros__parameters:` is allowed, found `params`"),
            ("n:\n  ros__parameters: !tag\n    a: 1\n", "``: a map is not a parameter value"),
        ] {
            assert!(err(text).ends_with(why), "{text:?}: {}", err(text));
        }
        // a bare value under ros__parameters is a parameter with an empty name
        assert_eq!(ok("n:\n  ros__parameters: 5\n"), vec![(String::new(), Int(5), None)]);
    }

    #[test]
    fn tagged_values_and_maps() {
        let text =
            params("    a: !!str 5\n    b: !!int '5'\n    c: !!float 5\n    d: !custom 5\n    e: !!bool true\n    f: !!map\n      g: 1\n");
        assert_eq!(
            ok(&text),
            vec![
                one("a", Str("5".into()), 3),
                one("b", Int(5), 4),
                one("c", Double(5.0), 5),
                one("d", Int(5), 6),
                one("e", Bool(true), 7),
                one("f.g", Int(1), 9),
            ]
        );
        // a map with a local tag is a value, not a nested block
        assert!(err(&params("    a: !tag\n      b: 1\n")).ends_with("`a`: a map is not a parameter value"));
        assert!(err(&params("    a: !!null ~\n")).ends_with("`a`: empty value (null)"));
    }

    #[test]
    fn keys_that_are_not_strings_are_printed_as_yaml() {
        let text = params(concat!(
            "    1: 5\n    true: 6\n    ~: 7\n    1.5: 8\n    1e3: 9\n    0x10: 10\n    007: 11\n    -0: 12\n",
            "    .inf: 13\n    .nan: 14\n    1e20: 15\n    0.00005: 16\n    1e-7: 17\n    1e16: 18\n    1e15: 19\n",
            "    -1e400: 20\n    !foo a: 21\n    !!str 5: 22\n    \"\": 23\n    key with spaces: 24\n    \"quoted.key\": 25\n    ünï: 26\n",
        ));
        let got: Vec<(String, Option<usize>)> = ok(&text).into_iter().map(|(k, _, l)| (k, l)).collect();
        let want: Vec<(&str, Option<usize>)> = vec![
            ("1", Some(3)),
            ("true", Some(4)),
            ("null", None),
            ("1.5", Some(6)),
            ("1000.0", None),
            ("16", None),
            ("007", Some(9)),
            ("0", None),
            (".inf", Some(11)),
            (".nan", Some(12)),
            ("1e20", Some(13)),
            ("0.00005", Some(14)),
            ("1e-7", Some(15)),
            ("1e16", Some(16)),
            ("1000000000000000.0", None),
            ("-1e400", None),
            ("!foo a", Some(19)),
            ("5", None),
            ("", Some(21)),
            ("key with spaces", Some(22)),
            ("quoted.key", Some(23)),
            ("ünï", Some(24)),
        ];
        assert_eq!(got, want.into_iter().map(|(k, l)| (k.to_string(), l)).collect::<Vec<_>>());
        let complex =
            params("    [1, 2]: 5\n    ? [1, [2, 3]]\n    : 6\n    ? {a: 1, b: [1, 2]}\n    : 7\n    ? {}\n    : 8\n    ? []\n    : 9\n");
        let keys: Vec<String> = ok(&complex).into_iter().map(|(k, _, _)| k).collect();
        assert_eq!(keys, ["- 1\n- 2", "- 1\n- - 2\n  - 3", "a: 1\nb:\n- 1\n- 2", "{}", "[]"]);
    }
}
