//! The YAML reader behind `-p` values and params files: [`saphyr_parser`]
//! events built into a small [`Node`] tree.
//!
//! Scalars are typed exactly as serde_yaml 0.9 (the parser this project used
//! before; its semantics are the ones the parameter code, the shipped files and
//! the tests were written against) typed them, rather than by saphyr's own
//! YAML 1.2 resolver, which differs at the edges (`007`, `0b101`, `-0x1F`,
//! `1e999`, `!!int '5'`). Its limits are kept too: lists and maps nest at most
//! [`MAX_DEPTH`] levels, aliases expand at most [`MAX_JUMPS_PER_EVENT`] times
//! per event of the document, a key may not repeat in a map (compared by value:
//! `a` and `'a'`, `1` and `0x1` are the same key), and a text holds at most one
//! document. `<<` merge keys are not applied (neither serde_yaml nor rcl does):
//! `<<` is an ordinary key.

use std::collections::{HashMap, HashSet};

use saphyr_parser::{Event, Marker, Parser, ScalarStyle, ScanError, Span};

mod scalar;

pub(crate) use scalar::format_float;
use scalar::{full_tag, scalar};

/// Deepest nesting of lists and maps (serde_yaml's recursion limit).
pub(crate) const MAX_DEPTH: usize = 128;

/// Alias expansions allowed per event of the document (serde_yaml's repetition limit).
pub(crate) const MAX_JUMPS_PER_EVENT: usize = 100;

/// A loaded YAML value.
#[derive(Debug, Clone)]
pub(crate) enum Node {
    /// `~`, `null`, or nothing.
    Null,
    /// `true` / `false` (also `True`, `TRUE`, ...).
    Bool(bool),
    /// An integer in the i64 range.
    Int(i64),
    /// An integer above `i64::MAX` (up to `u64::MAX`).
    UInt(u64),
    /// A floating-point number.
    Float(f64),
    /// A string.
    Str(String),
    /// A list.
    Seq(Vec<Node>),
    /// A map, in file order.
    Map(Vec<(Node, Node)>),
    /// A value with a local tag (`!name`), e.g. `!custom 5`.
    Tagged(String, Box<Node>),
}

/// Why a text is not YAML this reader accepts.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(crate) enum YamlError {
    /// Not YAML at all (saphyr-parser's message and position).
    #[error("{0}")]
    Syntax(#[from] ScanError),
    /// A second document (`---`) in the text.
    #[error("more than one YAML document (a second `---`) is not supported")]
    MultipleDocuments,
    /// The same key twice in one map.
    #[error("duplicate key {key} at line {line} column {column}")]
    DuplicateKey {
        /// The key, as YAML (strings quoted).
        key: String,
        /// 1-based line of the second occurrence.
        line: usize,
        /// 1-based column of the second occurrence.
        column: usize,
    },
    /// Lists and maps nested deeper than [`MAX_DEPTH`].
    #[error("lists and maps nested deeper than {MAX_DEPTH} levels at line {line} column {column}")]
    TooDeep {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
    },
    /// An alias inside the node its anchor names (`&a [1, *a]`).
    #[error("alias at line {line} column {column} refers to the node it is part of")]
    RecursiveAlias {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
    },
    /// Aliases that expand too often (a "billion laughs" document).
    #[error("aliases expand too often (more than {MAX_JUMPS_PER_EVENT} times per node written)")]
    TooManyAliases,
    /// A scalar that its core schema tag (`!!int`, ...) does not accept.
    #[error("`{value}` is not {expected} (tag `!!{tag}`) at line {line} column {column}")]
    BadTaggedScalar {
        /// The scalar as written.
        value: String,
        /// The tag suffix (`int`, `float`, `bool`, `null`).
        tag: String,
        /// What the tag wants.
        expected: &'static str,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
    },
    /// An integer that fits 128 bits but not 64 (rejected, as serde_yaml did).
    #[error("integer `{value}` is out of the 64-bit range at line {line} column {column}")]
    IntegerRange {
        /// The integer as written.
        value: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
    },
}

impl Node {
    /// The string, looking through local tags (as serde_yaml's `as_str`).
    pub(crate) fn as_str(&self) -> Option<&str> {
        match self {
            Node::Str(s) => Some(s),
            Node::Tagged(_, v) => v.as_str(),
            _ => None,
        }
    }

    /// The node as block YAML text, without a trailing newline (as
    /// `serde_yaml::to_string(..).trim()` printed it): names a key that is not a string.
    pub(crate) fn to_yaml_text(&self) -> String {
        let mut out = String::new();
        self.write_block(&mut out, 0);
        out
    }

    fn write_block(&self, out: &mut String, indent: usize) {
        match self {
            Node::Seq(items) if !items.is_empty() => {
                for (i, item) in items.iter().enumerate() {
                    if i > 0 {
                        out.push('\n');
                        out.push_str(&" ".repeat(indent));
                    }
                    out.push_str("- ");
                    item.write_block(out, indent + 2);
                }
            }
            Node::Map(entries) if !entries.is_empty() => {
                for (i, (k, v)) in entries.iter().enumerate() {
                    if i > 0 {
                        out.push('\n');
                        out.push_str(&" ".repeat(indent));
                    }
                    k.write_block(out, indent);
                    out.push(':');
                    match v {
                        Node::Seq(s) if !s.is_empty() => {
                            out.push('\n');
                            out.push_str(&" ".repeat(indent));
                            v.write_block(out, indent);
                        }
                        Node::Map(m) if !m.is_empty() => {
                            out.push('\n');
                            out.push_str(&" ".repeat(indent + 2));
                            v.write_block(out, indent + 2);
                        }
                        _ => {
                            out.push(' ');
                            v.write_block(out, indent);
                        }
                    }
                }
            }
            Node::Seq(_) => out.push_str("[]"),
            Node::Map(_) => out.push_str("{}"),
            Node::Null => out.push_str("null"),
            Node::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
            Node::Int(i) => out.push_str(&i.to_string()),
            Node::UInt(u) => out.push_str(&u.to_string()),
            Node::Float(f) => out.push_str(&format_float(*f)),
            Node::Str(s) => out.push_str(s),
            Node::Tagged(tag, v) => {
                out.push_str(tag);
                out.push(' ');
                v.write_block(out, indent);
            }
        }
    }

    /// serde_yaml's `Debug` of a value (`Number(1)`, `String("a")`, `Sequence [..]`),
    /// kept for the messages that print a key that is not a node name.
    pub(crate) fn debug_text(&self) -> String {
        match self {
            Node::Null => "Null".into(),
            Node::Bool(b) => format!("Bool({b})"),
            Node::Int(_) | Node::UInt(_) | Node::Float(_) => format!("Number({})", self.to_yaml_text()),
            Node::Str(s) => format!("String({s:?})"),
            Node::Seq(items) => format!("Sequence [{}]", items.iter().map(Node::debug_text).collect::<Vec<_>>().join(", ")),
            Node::Map(entries) => {
                let entry = |(k, v): &(Node, Node)| {
                    let key = match k {
                        Node::Str(s) => format!("{s:?}"),
                        Node::Bool(_) | Node::Int(_) | Node::UInt(_) | Node::Float(_) => k.to_yaml_text(),
                        other => other.debug_text(),
                    };
                    format!("{key}: {}", v.debug_text())
                };
                format!("Mapping {{{}}}", entries.iter().map(entry).collect::<Vec<_>>().join(", "))
            }
            Node::Tagged(tag, v) => format!("TaggedValue {{ tag: {tag}, value: {} }}", v.debug_text()),
        }
    }

    /// The key in a duplicate-key message: strings quoted, others as YAML.
    fn key_text(&self) -> String {
        match self {
            Node::Str(s) => format!("{s:?}"),
            other => format!("`{}`", other.to_yaml_text()),
        }
    }

    /// A string equal for equal keys, as serde_yaml compared them: by value
    /// (`1` = `0x1`, `0.0` = `-0.0`, NaN = NaN), maps regardless of order, tags
    /// with or without their leading `!`.
    fn fingerprint(&self, out: &mut String) {
        match self {
            Node::Null => out.push('~'),
            Node::Bool(b) => out.push_str(if *b { "T" } else { "F" }),
            Node::Int(i) => out.push_str(&format!("i{i};")),
            Node::UInt(u) => out.push_str(&format!("i{u};")),
            Node::Float(f) if f.is_nan() => out.push_str("fnan;"),
            Node::Float(f) if *f == 0.0 => out.push_str("f0;"),
            Node::Float(f) => out.push_str(&format!("f{};", f.to_bits())),
            Node::Str(s) => out.push_str(&format!("s{}:{s}", s.len())),
            Node::Seq(items) => {
                out.push_str(&format!("[{}:", items.len()));
                items.iter().for_each(|i| i.fingerprint(out));
                out.push(']');
            }
            Node::Map(entries) => {
                let mut parts: Vec<String> = entries
                    .iter()
                    .map(|(k, v)| {
                        let mut s = String::new();
                        k.fingerprint(&mut s);
                        s.push('=');
                        v.fingerprint(&mut s);
                        s
                    })
                    .collect();
                parts.sort();
                out.push_str(&format!("{{{}:", parts.len()));
                parts.iter().for_each(|p| out.push_str(&format!("{}:{p}", p.len())));
                out.push('}');
            }
            Node::Tagged(tag, v) => {
                let tag = tag.strip_prefix('!').unwrap_or(tag);
                out.push_str(&format!("!{}:{tag}", tag.len()));
                v.fingerprint(out);
            }
        }
    }
}

/// Loads a text holding at most one YAML document (none, or only comments, is [`Node::Null`]).
pub(crate) fn load(text: &str) -> Result<Node, YamlError> {
    let mut b = Builder { stack: Vec::new(), anchors: HashMap::new(), doc: None, docs: 0, events: 0, jumps: 0, eof: EndOfText::of(text) };
    for ev in Parser::new_from_str(text) {
        let (ev, span) = ev?;
        b.event(ev, span)?;
    }
    if b.jumps > MAX_JUMPS_PER_EVENT.saturating_mul(b.events) {
        return Err(YamlError::TooManyAliases);
    }
    Ok(b.doc.unwrap_or(Node::Null))
}

/// How the text ends, to type a block scalar ended by the end of the text as
/// serde_yaml (libyaml) did: saphyr-parser gives `|\n  text` (no final line
/// break) a final `\n`, libyaml and the YAML spec do not.
struct EndOfText {
    /// Length in chars (the unit of saphyr's markers).
    chars: usize,
    /// Whether the last line has content and no line break.
    open_last_line: bool,
}

impl EndOfText {
    fn of(text: &str) -> EndOfText {
        let last_line = text.rsplit(['\n', '\r']).next().unwrap_or("");
        EndOfText { chars: text.chars().count(), open_last_line: !last_line.trim_matches([' ', '\t']).is_empty() }
    }
}

/// A collection being read.
struct Frame {
    /// Its items so far.
    kind: FrameKind,
    /// Its anchor id (0: none).
    anchor: usize,
    /// Its local tag, if any.
    tag: Option<String>,
    /// Deepest nesting of lists and maps among its items.
    depth: usize,
    /// Alias expansions within it.
    jumps: usize,
    /// Where it starts.
    start: Marker,
}

enum FrameKind {
    Seq(Vec<Node>),
    Map {
        entries: Vec<(Node, Node)>,
        /// The key read, waiting for its value, and where it is.
        key: Option<(Node, Marker)>,
        /// Fingerprints of the keys so far.
        seen: HashSet<String>,
    },
}

/// An anchored node, for its aliases.
struct Anchored {
    node: Node,
    depth: usize,
    jumps: usize,
}

struct Builder {
    stack: Vec<Frame>,
    anchors: HashMap<usize, Anchored>,
    doc: Option<Node>,
    docs: usize,
    events: usize,
    jumps: usize,
    eof: EndOfText,
}

fn position(m: &Marker) -> (usize, usize) {
    (m.line(), m.col() + 1)
}

impl Builder {
    fn event(&mut self, ev: Event<'_>, span: Span) -> Result<(), YamlError> {
        let (line, column) = position(&span.start);
        let is_seq = matches!(ev, Event::SequenceStart(..));
        match ev {
            Event::Nothing | Event::StreamStart | Event::StreamEnd | Event::DocumentEnd => Ok(()),
            Event::DocumentStart(_) => {
                self.docs += 1;
                if self.docs > 1 {
                    return Err(YamlError::MultipleDocuments);
                }
                Ok(())
            }
            Event::Scalar(v, style, anchor, tag) => {
                self.events += 1;
                let mut v = v.into_owned();
                if matches!(style, ScalarStyle::Literal | ScalarStyle::Folded)
                    && span.end.index() == self.eof.chars
                    && self.eof.open_last_line
                    && v.ends_with('\n')
                {
                    v.pop();
                }
                let node = scalar(v, style, tag.as_deref(), line, column)?;
                self.insert(node, anchor, 0, 0, span.start)
            }
            Event::SequenceStart(anchor, tag) | Event::MappingStart(anchor, tag) => {
                self.events += 1;
                if self.stack.len() + 1 > MAX_DEPTH {
                    return Err(YamlError::TooDeep { line, column });
                }
                let kind = if is_seq {
                    FrameKind::Seq(Vec::new())
                } else {
                    FrameKind::Map { entries: Vec::new(), key: None, seen: HashSet::new() }
                };
                let tag = tag.map(|t| full_tag(&t)).filter(|t| t.starts_with('!'));
                self.stack.push(Frame { kind, anchor, tag, depth: 0, jumps: 0, start: span.start });
                Ok(())
            }
            Event::SequenceEnd | Event::MappingEnd => {
                self.events += 1;
                let Some(frame) = self.stack.pop() else {
                    return Ok(());
                };
                let node = match frame.kind {
                    FrameKind::Seq(items) => Node::Seq(items),
                    FrameKind::Map { entries, .. } => Node::Map(entries),
                };
                let node = match frame.tag {
                    Some(tag) => Node::Tagged(tag, Box::new(node)),
                    None => node,
                };
                self.insert(node, frame.anchor, frame.depth + 1, frame.jumps, frame.start)
            }
            Event::Alias(id) => {
                self.events += 1;
                let Some(a) = self.anchors.get(&id) else {
                    return Err(YamlError::RecursiveAlias { line, column });
                };
                if self.stack.len() + a.depth > MAX_DEPTH {
                    return Err(YamlError::TooDeep { line, column });
                }
                let jumps = a.jumps.saturating_add(1);
                self.jumps = self.jumps.saturating_add(jumps);
                // serde_yaml checked the expansions against the document's events
                // once all were read; the rest of the text (n chars) holds fewer
                // than 4n + 8 more, so this stops a runaway expansion early
                // without rejecting anything serde_yaml accepted
                let rest = self.eof.chars.saturating_sub(span.start.index());
                let most_events = self.events.saturating_add(rest.saturating_mul(4)).saturating_add(8);
                if self.jumps > MAX_JUMPS_PER_EVENT.saturating_mul(most_events) {
                    return Err(YamlError::TooManyAliases);
                }
                let (node, depth) = (a.node.clone(), a.depth);
                self.insert(node, 0, depth, jumps, span.start)
            }
        }
    }

    /// Puts a finished node into the collection being read (or makes it the document).
    fn insert(&mut self, node: Node, anchor: usize, depth: usize, jumps: usize, at: Marker) -> Result<(), YamlError> {
        if anchor > 0 {
            self.anchors.insert(anchor, Anchored { node: node.clone(), depth, jumps });
        }
        let Some(frame) = self.stack.last_mut() else {
            self.doc = Some(node);
            return Ok(());
        };
        frame.depth = frame.depth.max(depth);
        frame.jumps = frame.jumps.saturating_add(jumps);
        match &mut frame.kind {
            FrameKind::Seq(items) => items.push(node),
            FrameKind::Map { entries, key, seen } => match key.take() {
                None => *key = Some((node, at)),
                Some((k, key_at)) => {
                    let mut fp = String::new();
                    k.fingerprint(&mut fp);
                    if !seen.insert(fp) {
                        let (line, column) = position(&key_at);
                        return Err(YamlError::DuplicateKey { key: k.key_text(), line, column });
                    }
                    entries.push((k, node));
                }
            },
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_print_as_serde_yaml_printed_them() {
        for (f, s) in [
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (1.0, "1.0"),
            (1.5, "1.5"),
            (-2.5, "-2.5"),
            (1000.0, "1000.0"),
            (1e15, "1000000000000000.0"),
            (1e16, "1e16"),
            (1.25e16, "1.25e16"),
            (1e20, "1e20"),
            (0.001, "0.001"),
            (0.0001, "0.0001"),
            (0.00005, "0.00005"),
            (1.5e-5, "0.000015"),
            (1e-5, "0.00001"),
            (1e-6, "1e-6"),
            (1.5e-7, "1.5e-7"),
            (123.456, "123.456"),
            (9.223372036854776e18, "9.223372036854776e18"),
            (f64::MAX, "1.7976931348623157e308"),
            (f64::MIN_POSITIVE, "2.2250738585072014e-308"),
            (f64::INFINITY, ".inf"),
            (f64::NEG_INFINITY, "-.inf"),
            (f64::NAN, ".nan"),
        ] {
            assert_eq!(format_float(f), s, "{f:e}");
        }
    }

    #[test]
    fn block_scalars_at_the_end_of_the_text() {
        let s = |t: &str| match load(t) {
            Ok(Node::Str(s)) => s,
            other => panic!("{t:?}: {other:?}"),
        };
        // no final line break: none in the value (libyaml, YAML 1.2)
        assert_eq!(s("|\n  text"), "text");
        assert_eq!(s("|+\n  text"), "text");
        assert_eq!(s(">\n  folded\n  more"), "folded more");
        // with one, or a last line of blanks: kept
        assert_eq!(s("|\n  text\n"), "text\n");
        assert_eq!(s("|\n  text\n  "), "text\n");
        assert_eq!(s("|-\n  text"), "text");
    }

    #[test]
    fn limits() {
        assert!(load(&format!("{}1{}", "[".repeat(MAX_DEPTH), "]".repeat(MAX_DEPTH))).is_ok());
        assert!(matches!(
            load(&format!("{}1{}", "[".repeat(MAX_DEPTH + 1), "]".repeat(MAX_DEPTH + 1))),
            Err(YamlError::TooDeep { line: 1, column: 129 })
        ));
        // nesting counts through aliases
        let via_alias = |d: usize| format!("a: &x {}1{}\nb: {}*x{}", "[".repeat(100), "]".repeat(100), "[".repeat(d), "]".repeat(d));
        assert!(load(&via_alias(27)).is_ok());
        assert!(matches!(load(&via_alias(28)), Err(YamlError::TooDeep { .. })));
        assert!(matches!(load("&a [1, *a]"), Err(YamlError::RecursiveAlias { line: 1, column: 8 })));
        assert!(matches!(load("{a: 1, 'a': 2}"), Err(YamlError::DuplicateKey { line: 1, column: 8, .. })));
        assert!(matches!(load("1\n---\n2"), Err(YamlError::MultipleDocuments)));
        assert!(matches!(load("!!int x"), Err(YamlError::BadTaggedScalar { .. })));
        assert!(matches!(load("18446744073709551616"), Err(YamlError::IntegerRange { .. })));
        assert!(matches!(load("*a"), Err(YamlError::Syntax(_))));
    }

    #[test]
    fn keys_compare_by_value() {
        for dup in [
            "{1: a, 0x1: b}",
            "{0.0: a, -0.0: b}",
            "{.nan: a, .NaN: b}",
            "{a: 1, \"a\": 2}",
            "{~: a, null: b}",
            "{[1, 2]: a, [1, 0x2]: b}",
            "{{a: 1, b: 2}: x, {b: 2, a: 1}: y}",
            "{!t a: 1, !t a: 2}",
        ] {
            assert!(matches!(load(dup), Err(YamlError::DuplicateKey { .. })), "{dup}");
        }
        for distinct in ["{1: a, 1.0: b}", "{1: a, '1': b}", "{true: a, 'true': b}", "{[1, 2]: a, [2, 1]: b}", "{!t a: 1, a: 2}"] {
            assert!(load(distinct).is_ok(), "{distinct}");
        }
    }
}
