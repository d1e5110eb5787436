#!/usr/bin/env python3
"""The house rules of issues #25 and #38, checked on the source tree (no build):

* no import circle, of any length, between the files of a crate: `crate::…` paths and `super::…`
  paths (in `use` declarations, `pub use` included, and in code) make an edge from the file to the
  file of the module they name (the longest module prefix; an item of the crate root counts as
  lib.rs / main.rs); comments, doc comments (intra-doc links such as [`crate::x`] included) and
  string literals do not count, nor do `#[cfg(test)]` items and test-only modules; as before,
  `self::…` and bare paths to a child module (`pub use child::X` in a mod.rs) do not count either.
  Every circle is printed as a path `a -> b -> c -> a`, with the line of each edge;
* no non-test source file over 600 lines (`#[cfg(test)]` items, a file's test module included, and
  files named tests.rs or declared `#[cfg(test)] mod …;` do not count);
* no function of crates/core/src over 80 lines (from the line of `fn` to the line of its closing
  brace; test code excluded as above); the longest ones are listed.

Files are read with a small Rust lexer (comments, strings, raw strings, chars and lifetimes), and a
crate's modules are found as rustc finds them: from lib.rs / main.rs / bin/*.rs through the
`mod x;` declarations (x.rs or x/mod.rs, inline `mod a { mod b; }` included).

Usage: python3 scripts/house_check.py [--root DIR]
  --root DIR   the tree to check (default: this repository); e.g. an export of a commit:
               mkdir /tmp/t && git archive 7f6428c | tar -x -C /tmp/t && python3 scripts/house_check.py --root /tmp/t
Exit status 1 on any violation.
"""
import argparse
import glob
import os
import sys

MAX_LINES = 600
MAX_FN_LINES = 80
FN_RULE_DIR = "crates/core/src"
LONGEST_SHOWN = 10
MAX_CYCLES_PER_COMPONENT = 50

# ---------------------------------------------------------------------------------------------
# lexer


class Tok:
    __slots__ = ("text", "kind", "line")

    def __init__(self, text, kind, line):
        self.text, self.kind, self.line = text, kind, line

    def __repr__(self):
        return f"{self.text!r}@{self.line}"


def _is_ident_start(c):
    return c == "_" or c.isalpha()


def _is_ident_char(c):
    return c == "_" or c.isalnum()


def lex(src):
    """Rust tokens without comments: (text, kind, line); kind is ident, lit, life or punct."""
    toks = []
    i, n, line = 0, len(src), 1

    def skip_quoted(j, quote):
        # j is just after the opening quote; returns the index after the closing one
        nonlocal line
        while j < n:
            c = src[j]
            if c == "\\":
                if j + 1 < n and src[j + 1] == "\n":
                    line += 1
                j += 2
                continue
            if c == "\n":
                line += 1
            elif c == quote:
                return j + 1
            j += 1
        return n

    def skip_raw(j):
        # j at the 'r' of r#"…"#; returns the index after the closing delimiter
        nonlocal line
        j += 1
        hashes = 0
        while j < n and src[j] == "#":
            hashes += 1
            j += 1
        j += 1  # the opening quote
        close = '"' + "#" * hashes
        end = src.find(close, j)
        end = n if end < 0 else end + len(close)
        line += src.count("\n", j, end)
        return end

    while i < n:
        c = src[i]
        if c == "\n":
            line += 1
            i += 1
        elif c in " \t\r":
            i += 1
        elif src.startswith("//", i):
            j = src.find("\n", i)
            i = n if j < 0 else j
        elif src.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if src.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif src.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    if src[j] == "\n":
                        line += 1
                    j += 1
            i = j
        elif c == '"':
            start = line
            i = skip_quoted(i + 1, '"')
            toks.append(Tok('""', "lit", start))
        elif c in "bcr" and (
            src.startswith(('r"', 'r#"', 'r##'), i) or src.startswith(('br"', 'br#', 'cr"', 'cr#'), i)
        ):
            start = line
            i = skip_raw(i + (0 if c == "r" else 1))
            toks.append(Tok('""', "lit", start))
        elif c in "bc" and i + 1 < n and src[i + 1] == '"':
            start = line
            i = skip_quoted(i + 2, '"')
            toks.append(Tok('""', "lit", start))
        elif c == "b" and i + 1 < n and src[i + 1] == "'":
            i = skip_quoted(i + 2, "'")
            toks.append(Tok("''", "lit", line))
        elif c == "'":
            # a char literal ('a', '\n', '\u{1F600}', '{') or a lifetime / label ('a, 'static)
            if i + 1 < n and src[i + 1] == "\\":
                i = skip_quoted(i + 1, "'")
                toks.append(Tok("''", "lit", line))
            elif i + 2 < n and src[i + 2] == "'":
                i += 3
                toks.append(Tok("''", "lit", line))
            else:
                j = i + 1
                while j < n and _is_ident_char(src[j]):
                    j += 1
                toks.append(Tok(src[i:j], "life", line))
                i = max(j, i + 1)
        elif c == "r" and src.startswith("r#", i) and i + 2 < n and _is_ident_start(src[i + 2]):
            j = i + 2
            while j < n and _is_ident_char(src[j]):
                j += 1
            toks.append(Tok(src[i + 2 : j], "ident", line))
            i = j
        elif _is_ident_start(c):
            j = i + 1
            while j < n and _is_ident_char(src[j]):
                j += 1
            toks.append(Tok(src[i:j], "ident", line))
            i = j
        elif c.isdigit():
            j = i + 1
            while j < n and (_is_ident_char(src[j]) or (src[j] == "." and j + 1 < n and src[j + 1].isdigit())):
                j += 1
            toks.append(Tok(src[i:j], "lit", line))
            i = j
        elif src.startswith(("::", "->", "=>"), i):
            toks.append(Tok(src[i : i + 2], "punct", line))
            i += 2
        else:
            toks.append(Tok(c, "punct", line))
            i += 1
    return toks


# ---------------------------------------------------------------------------------------------
# one file

ITEM_KEYWORDS = {
    "fn", "mod", "impl", "struct", "enum", "union", "trait", "use", "const", "static", "type",
    "macro_rules", "extern", "unsafe", "async", "default", "auto",
}
OPEN, CLOSE = "([{", ")]}"


def match_close(toks, i):
    """Index of the bracket closing the one at toks[i]."""
    depth = 0
    for j in range(i, len(toks)):
        t = toks[j]
        if t.kind != "punct":
            continue
        if t.text in OPEN:
            depth += 1
        elif t.text in CLOSE:
            depth -= 1
            if depth == 0:
                return j
    return len(toks) - 1


def is_test_cfg(attr):
    """attr: the tokens inside #[…]; true for cfg(test) and cfg(all(…, test, …))."""
    texts = [t.text for t in attr]
    if texts == ["cfg", "(", "test", ")"]:
        return True
    if texts[:4] == ["cfg", "(", "all", "("]:
        depth = 0
        for t in texts[3:]:
            if t in OPEN:
                depth += 1
            elif t in CLOSE:
                depth -= 1
            elif t == "test" and depth == 1:
                return True
    return False


def skip_item(toks, i):
    """The item (or field, statement, arm) starting at toks[i], after a #[cfg(test)]: returns
    (index after it, its last line, the name when it is `mod name;`)."""
    n = len(toks)
    j = i
    while j + 1 < n and toks[j].text == "#" and toks[j + 1].text == "[":
        j = match_close(toks, j + 1) + 1
    k = j
    if k < n and toks[k].text == "pub":
        k += 1
        if k < n and toks[k].text == "(":
            k = match_close(toks, k) + 1
    is_item = k < n and toks[k].kind == "ident" and toks[k].text in ITEM_KEYWORDS
    decl = None
    if is_item and toks[k].text == "mod" and k + 2 < n and toks[k + 2].text == ";":
        decl = toks[k + 1].text
    depth = 0
    while j < n:
        t = toks[j]
        if t.kind == "punct":
            if t.text in OPEN:
                depth += 1
            elif t.text in CLOSE:
                if depth == 0:  # the enclosing block ends: the item ended before it
                    return j, toks[j - 1].line, decl
                depth -= 1
                if depth == 0 and t.text == "}" and is_item:
                    return j + 1, t.line, decl
            elif depth == 0 and (t.text == ";" or (t.text == "," and not is_item)):
                return j + 1, t.line, decl
        j += 1
    return n, toks[-1].line, decl


def parse_use_tree(toks, i, prefix, out):
    """A use tree at toks[i] under the path prefix; appends (full path as a list of segments, the
    name it binds or None for a glob) to out and returns the index after the tree."""
    segs = list(prefix)
    n = len(toks)
    while i < n:
        t = toks[i]
        if t.text == "::":
            i += 1
        elif t.text == "{":
            i += 1
            while i < n and toks[i].text != "}":
                if toks[i].text == ",":
                    i += 1
                    continue
                i = parse_use_tree(toks, i, segs, out)
            return i + 1
        elif t.text == "*":
            out.append((segs, None))
            return i + 1
        elif t.kind == "ident" or t.text == "$":
            if t.text == "$":  # $crate
                i += 1
                continue
            segs.append(t.text)
            i += 1
            if i < n and toks[i].text == "::":
                continue
            name = segs[-1] if segs[-1] != "self" else (segs[-2] if len(segs) > 1 else None)
            if i + 1 < n and toks[i].text == "as":
                name = toks[i + 1].text
                i += 2
            out.append((segs, name))
            return i
        else:
            return i
    return i


def angle_levels(toks):
    """(index, token, depth in `<…>` outside it) for each token: `<` and `>` get the depth of
    what they enclose from the outside."""
    depth = 0
    for k, t in enumerate(toks):
        if t.text == ">":
            depth -= 1
        yield k, t, depth
        if t.text == "<":
            depth += 1


class FileInfo:
    def __init__(self, path):
        self.path = path
        with open(path, encoding="utf-8") as f:
            self.text = f.read()
        lines = self.text.split("\n")
        if lines and lines[-1] == "":
            lines.pop()
        self.lines = lines
        self.mod_decls = []  # (inline module path, name, test-only)
        self.paths = []  # (inline module path, segments, line)
        self.functions = []  # (qualified name, first line, last line)
        self.test_spans = []  # (first line, last line)
        self.top_names = set()  # items and `use` leaves at the top level (crate root resolution)
        self.test_only = False  # #![cfg(test)]
        self._parse(lex(self.text))

    def non_test_lines(self):
        test = set()
        for a, b in self.test_spans:
            # a doc comment or attribute right above the #[cfg(test)] belongs to the item
            while a > 1 and self.lines[a - 2].strip().startswith(("///", "#[")):
                a -= 1
            test.update(range(a, b + 1))
        return len(self.lines) - len(test)

    def _parse(self, toks):
        n = len(toks)
        frames = []  # (kind, name, first line); kind: mod, impl, trait, fn, block
        pending = None  # (kind, name, first line, paren depth) waiting for its `{`
        pdepth = 0
        i = 0

        def inline_path():
            return [f[1] for f in frames if f[0] == "mod"]

        def at_top():
            return not frames

        while i < n:
            t = toks[i]
            x = t.text
            prev = toks[i - 1].text if i else None
            if t.kind == "punct":
                if x == "#" and i + 1 < n and toks[i + 1].text in ("[", "!"):
                    inner = toks[i + 1].text == "!"
                    j = i + 2 if inner else i + 1
                    if j >= n or toks[j].text != "[":
                        i += 1
                        continue
                    end = match_close(toks, j)
                    if is_test_cfg(toks[j + 1 : end]):
                        if inner:
                            if at_top():
                                self.test_only = True
                            i = end + 1
                            continue
                        k, last, decl = skip_item(toks, end + 1)
                        self.test_spans.append((t.line, last))
                        if decl:
                            self.mod_decls.append((inline_path(), decl, True))
                        i = k
                        continue
                    i = end + 1
                    continue
                if x in "([":
                    pdepth += 1
                elif x in ")]":
                    pdepth -= 1
                elif x == "{":
                    if pending and pending[3] == pdepth:
                        frames.append(pending[:3])
                        pending = None
                    else:
                        frames.append(("block", None, t.line))
                elif x == "}":
                    if frames:
                        kind, name, first = frames.pop()
                        if kind == "fn":
                            self.functions.append((self._qualified(frames, name), first, t.line))
                elif x == ";":
                    if pending and pending[3] == pdepth:
                        pending = None
                i += 1
                continue
            if t.kind != "ident":
                i += 1
                continue
            nxt = toks[i + 1] if i + 1 < n else None
            if x == "use" and nxt is not None and nxt.text != "<":
                out = []
                j = parse_use_tree(toks, i + 1, [], out)
                for segs, name in out:
                    self.paths.append((inline_path(), segs, t.line))
                    if at_top() and name:
                        self.top_names.add(name)
                while j < n and toks[j].text != ";":
                    j += 1
                i = j + 1
                continue
            if x in ("crate", "super") and nxt is not None and nxt.text == "::" and prev != "in":
                segs = [x]
                j = i + 1
                while j + 1 < n and toks[j].text == "::" and toks[j + 1].kind == "ident":
                    segs.append(toks[j + 1].text)
                    j += 2
                self.paths.append((inline_path(), segs, t.line))
                i = j
                continue
            if x == "mod" and nxt is not None and nxt.kind == "ident" and i + 2 < n:
                after = toks[i + 2].text
                if after == ";":
                    self.mod_decls.append((inline_path(), nxt.text, False))
                    i += 3
                    continue
                if after == "{":
                    pending = ("mod", nxt.text, t.line, pdepth)
                    i += 2
                    continue
            if x == "impl" and prev in (None, ";", "}", "{", "]", "unsafe", "default"):
                pending = ("impl", self._impl_name(toks, i + 1), t.line, pdepth)
            elif x == "trait" and nxt is not None and nxt.kind == "ident":
                pending = ("trait", nxt.text, t.line, pdepth)
            elif x == "fn" and nxt is not None and nxt.kind == "ident":
                pending = ("fn", nxt.text, t.line, pdepth)
                if at_top():
                    self.top_names.add(nxt.text)
                i += 2
                continue
            elif x in ("struct", "enum", "union", "type", "const", "static") and at_top():
                if nxt is not None and nxt.kind == "ident":
                    self.top_names.add(nxt.text)
            elif x == "macro_rules" and i + 2 < n and toks[i + 1].text == "!":
                self.top_names.add(toks[i + 2].text)
            i += 1

    @staticmethod
    def _impl_name(toks, i):
        """The self type of the impl whose header starts at toks[i] (after `impl`)."""
        header = []
        while i < len(toks) and toks[i].text not in ("{", ";"):
            header.append(toks[i])
            i += 1
        levels = list(angle_levels(header))
        # drop the impl's generics, then the trait of `impl Trait for Type`
        if header and header[0].text == "<":
            k = next((k for k, t, d in levels if t.text == ">" and d == 0), len(header) - 1)
            levels = levels[k + 1 :]
        k = next((k for k, t, d in levels if t.text == "for" and d == 0), None)
        if k is not None:
            levels = [lv for lv in levels if lv[0] > k]
        name = None
        for _, t, d in levels:
            if d != 0:
                continue
            if t.text == "where":
                break
            if t.kind == "ident" and t.text not in ("dyn", "mut", "const", "unsafe"):
                name = t.text
        return name or "impl"

    @staticmethod
    def _qualified(frames, name):
        for kind, owner, _ in reversed(frames):
            if kind in ("impl", "trait", "fn"):
                return f"{owner}::{name}"
        return name


# ---------------------------------------------------------------------------------------------
# a crate: its module tree, import graph and circles


class Crate:
    """One crate of a src directory: its root file (lib.rs, main.rs, bin/x.rs) and the modules
    reached from it. modules: module path ('' for the root, 'a::b') -> (file, test-only)."""

    def __init__(self, src, root_file, files):
        self.src = src
        self.root_file = root_file
        self.files = files  # path -> FileInfo (shared between the crates of one src)
        self.modules = {}
        self._walk("", root_file, False)

    def info(self, path):
        if path not in self.files:
            self.files[path] = FileInfo(path)
        return self.files[path]

    def _walk(self, mod, path, test):
        fi = self.info(path)
        test = test or fi.test_only or os.path.basename(path) == "tests.rs"
        self.modules[mod] = (path, test)
        base = os.path.dirname(path)
        stem = os.path.basename(path)[:-3]
        if path != self.root_file and stem != "mod":
            base = os.path.join(base, stem)
        for inline, name, decl_test in fi.mod_decls:
            d = os.path.join(base, *inline)
            child = "::".join(p for p in [mod] + inline + [name] if p)
            for cand in (os.path.join(d, name + ".rs"), os.path.join(d, name, "mod.rs")):
                if os.path.isfile(cand):
                    self._walk(child, cand, test or decl_test)
                    break

    def resolve(self, mod, inline, segs):
        """The module (of self.modules) a path written in module `mod`, inside its inline
        modules `inline`, names; None for paths outside the rules (extern crates, self::, …)."""
        if not segs:
            return None
        if segs[0] == "crate":
            abs_path = segs[1:]
        elif segs[0] == "super":
            base = (mod.split("::") if mod else []) + list(inline)
            k = 0
            while k < len(segs) and segs[k] == "super":
                if not base:
                    return None
                base = base[:-1]
                k += 1
            abs_path = base + segs[k:]
        else:
            return None
        abs_path = [s for s in abs_path if s != "self"]
        for k in range(len(abs_path), 0, -1):
            cand = "::".join(abs_path[:k])
            if cand in self.modules:
                return cand
        if abs_path and abs_path[0] in self.info(self.root_file).top_names:
            return ""
        return None

    def graph(self):
        """module -> {module it imports: first line (in its file) of that import}"""
        g = {}
        for mod, (path, test) in self.modules.items():
            if test:
                continue
            edges = g.setdefault(mod, {})
            for inline, segs, line in self.info(path).paths:
                dep = self.resolve(mod, inline, segs)
                if dep is None or dep == mod or self.modules[dep][1]:
                    continue
                edges.setdefault(dep, line)
        return g


def strongly_connected(graph):
    """Tarjan's strongly connected components (iterative), each a sorted list."""
    index, low, on_stack, stack, comps = {}, {}, set(), [], []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            advanced = False
            for w in it:
                if w not in graph:
                    continue
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    advanced = True
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                comps.append(sorted(comp))
    return comps


def simple_cycles(graph, comp, limit):
    """The elementary circles inside one strongly connected component, each starting at its
    smallest module, shortest first; at most `limit` (returns (cycles, whether it stopped))."""
    members = set(comp)
    cycles = []
    truncated = False
    for s in sorted(comp):
        allowed = {m for m in members if m >= s}
        path, on_path = [s], {s}
        work = [iter(sorted(d for d in graph[s] if d in allowed))]
        while work:
            w = next(work[-1], None)
            if w is None:
                work.pop()
                on_path.discard(path.pop())
                continue
            if w == s:
                cycles.append(path + [s])
                if len(cycles) >= limit:
                    truncated = True
                    work = []
                    break
            elif w not in on_path:
                path.append(w)
                on_path.add(w)
                work.append(iter(sorted(d for d in graph[w] if d in allowed)))
        if truncated:
            break
    cycles.sort(key=lambda c: (len(c), c))
    return cycles, truncated


# ---------------------------------------------------------------------------------------------
# the tree


def source_dirs(root):
    dirs = [os.path.join(root, "src")] + sorted(glob.glob(os.path.join(root, "crates", "*", "src")))
    return [d for d in dirs if os.path.isdir(d)]


def crate_roots(src):
    roots = [os.path.join(src, f) for f in ("lib.rs", "main.rs")]
    roots += sorted(glob.glob(os.path.join(src, "bin", "*.rs")))
    roots += sorted(glob.glob(os.path.join(src, "bin", "*", "main.rs")))
    return [r for r in roots if os.path.isfile(r)]


def display(mod):
    return mod or "crate"


def check(root):
    """(violations, notes): lines to print; violations make the exit status 1."""
    bad, notes = [], []
    rel = lambda p: os.path.relpath(p, root)
    dirs = source_dirs(root)
    if not dirs:
        return [f"{root}: no src/ nor crates/*/src/"], notes
    core_fns = []
    for src in dirs:
        files = {}
        test_files = set()
        crates = [Crate(src, r, files) for r in crate_roots(src)]
        for c in crates:
            label = rel(src) if len(crates) == 1 else f"{rel(src)} ({os.path.relpath(c.root_file, src)})"
            g = c.graph()
            for comp in strongly_connected(g):
                if len(comp) < 2:
                    continue
                cycles, truncated = simple_cycles(g, comp, MAX_CYCLES_PER_COMPONENT)
                for cyc in cycles:
                    bad.append(f"{label}: import circle " + " -> ".join(display(m) for m in cyc))
                    for a, b in zip(cyc, cyc[1:]):
                        bad.append(f"    {display(a)} -> {display(b)}: {rel(c.modules[a][0])}:{g[a][b]}")
                if truncated:
                    bad.append(f"{label}: … more circles among " + ", ".join(display(m) for m in comp))
            test_files.update(p for p, test in c.modules.values() if test)
        # files no crate root reaches are still files of the tree: they are held to the rules too
        for path in sorted(glob.glob(os.path.join(src, "**", "*.rs"), recursive=True)):
            if path not in files:
                files[path] = FileInfo(path)
                if not any(path == c.root_file for c in crates):
                    notes.append(f"{rel(path)}: not reached by any `mod` declaration")
        for path in sorted(files):
            fi = files[path]
            if path in test_files or fi.test_only or os.path.basename(path) == "tests.rs":
                continue
            count = fi.non_test_lines()
            if count > MAX_LINES:
                bad.append(f"{rel(path)}: {count} non-test lines (> {MAX_LINES})")
            if os.path.normpath(rel(src)) == os.path.normpath(FN_RULE_DIR):
                spans = fi.test_spans
                for name, first, last in fi.functions:
                    if any(a <= first <= b for a, b in spans):
                        continue
                    core_fns.append((last - first + 1, rel(path), first, name))
    core_fns.sort(key=lambda f: (-f[0], f[1], f[2]))
    for lines, path, first, name in core_fns:
        if lines > MAX_FN_LINES:
            bad.append(f"{path}:{first}: fn {name}: {lines} lines (> {MAX_FN_LINES})")
    if core_fns:
        notes.append(f"longest functions of {FN_RULE_DIR} (non-test; the rule: at most {MAX_FN_LINES} lines):")
        for lines, path, first, name in core_fns[:LONGEST_SHOWN]:
            notes.append(f"  {lines:4d}  {path}:{first}  fn {name}")
    return bad, notes


def main(argv=None):
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap = argparse.ArgumentParser(description="The house rules of issues #25 and #38, checked on a source tree.")
    ap.add_argument("--root", default=here, help="the tree to check (default: this repository, %(default)s)")
    args = ap.parse_args(argv)
    bad, notes = check(os.path.abspath(args.root))
    for line in notes:
        print(line)
    for line in bad:
        print(line)
    n = sum(1 for b in bad if not b.startswith("    "))
    print("house rules: ok" if not bad else f"house rules: {n} violations")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
