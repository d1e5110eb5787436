#!/usr/bin/env python3
"""Pins scripts/house_check.py (issue #38): circles of any length, what counts as an import, the
600-line and 80-line rules, and the three-file circle of commit 7f6428c.

Usage: python3 scripts/test_house_check.py [-v]   (run by scripts/test.sh)
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile
import textwrap
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
CHECK = os.path.join(HERE, "house_check.py")
CIRCLE_COMMIT = "7f6428c"


def run_check(root):
    """(exit status, output) of house_check.py --root root."""
    p = subprocess.run([sys.executable, CHECK, "--root", root], capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


def circles(output):
    """The circles reported, each as a tuple rotated to start at its smallest module."""
    found = set()
    for m in re.finditer(r"^\S.*: import circle (.*)$", output, re.M):
        path = m.group(1).split(" -> ")
        assert path[0] == path[-1], m.group(0)
        ring = path[:-1]
        k = ring.index(min(ring))
        found.add(tuple(ring[k:] + ring[:k]))
    return found


def fn(name, body_lines):
    """A Rust fn of exactly body_lines + 2 lines (signature, body, closing brace)."""
    body = "".join(f"    let _x{i} = {i};\n" for i in range(body_lines))
    return f"pub fn {name}() {{\n{body}}}\n"


class Tree:
    """A throw-away source tree: files written from a dict of path -> text."""

    def __init__(self, files):
        self.root = tempfile.mkdtemp(prefix="house_check_")
        for path, text in files.items():
            full = os.path.join(self.root, path)
            os.makedirs(os.path.dirname(full), exist_ok=True)
            with open(full, "w", encoding="utf-8") as f:
                f.write(textwrap.dedent(text))

    def __enter__(self):
        return self

    def __exit__(self, *_):
        shutil.rmtree(self.root)

    def check(self):
        return run_check(self.root)


LIB = "mod a;\nmod b;\nmod c;\n"

# a -> b (plain use), b -> c (a multi-line nested use group in a mod.rs folder module),
# c -> a (a `pub use` through super::)
THREE_FILE_CIRCLE = {
    "crates/core/src/lib.rs": LIB,
    "crates/core/src/a.rs": """\
        use crate::b::B;
        pub struct A(pub B);
    """,
    "crates/core/src/b/mod.rs": """\
        use crate::{
            c::{
                C,
                D,
            },
        };
        pub struct B(pub C, pub D);
    """,
    "crates/core/src/c.rs": """\
        pub use super::a::A;
        pub struct C;
        pub struct D;
        pub fn make() -> Option<A> { None }
    """,
}


class TreeCase(unittest.TestCase):
    def check(self, files, status):
        """house_check.py's output on a tree of files, after asserting its exit status."""
        with Tree(files) as t:
            got, out = t.check()
        self.assertEqual(got, status, out)
        return out


class Circles(TreeCase):
    def test_three_file_circle_is_reported(self):
        out = self.check(THREE_FILE_CIRCLE, 1)
        self.assertEqual(circles(out), {("a", "b", "c")}, out)
        self.assertIn("crates/core/src: import circle a -> b -> c -> a", out)
        # each edge is shown with the line that makes it
        self.assertIn("b -> c: crates/core/src/b/mod.rs:1", out)
        self.assertIn("c -> a: crates/core/src/c.rs:1", out)

    def test_tree_without_circles_passes(self):
        files = dict(THREE_FILE_CIRCLE)
        files["crates/core/src/c.rs"] = "pub struct C;\npub struct D;\n"
        out = self.check(files, 0)
        self.assertEqual(circles(out), set(), out)
        self.assertIn("house rules: ok", out)

    def test_comments_doc_links_strings_and_tests_do_not_count(self):
        files = dict(THREE_FILE_CIRCLE)
        files["crates/core/src/c.rs"] = r'''
            //! The inner doc links [`crate::a`] and [`crate::a::A`].
            /* crate::a::A in a block comment, /* nested */ crate::a */
            pub struct C;
            /// See [`crate::a::A`] and [`super::a::A`].
            pub struct D;
            // use crate::a::A;
            pub fn text() -> (&'static str, &'static str, char) {
                ("crate::a::A {", r#"use super::a::A; }"#, '{')
            }
            #[cfg(test)]
            mod tests {
                use crate::a::A;
                use super::super::a;
            }
        '''
        out = self.check(files, 0)
        self.assertEqual(circles(out), set(), out)

    def test_path_in_code_counts(self):
        files = dict(THREE_FILE_CIRCLE)
        files["crates/core/src/c.rs"] = """\
            pub struct C;
            pub struct D;
            pub fn make() -> usize { std::mem::size_of::<crate::a::A>() }
        """
        out = self.check(files, 1)
        self.assertEqual(circles(out), {("a", "b", "c")}, out)

    def test_two_file_circle_and_other_crates(self):
        files = {
            "crates/tools/src/lib.rs": "pub mod x;\npub mod y;\n",
            "crates/tools/src/x.rs": "use crate::y::Y;\npub struct X(pub Y);\n",
            "crates/tools/src/y.rs": "pub struct Y;\npub fn x() -> Option<super::x::X> { None }\n",
        }
        out = self.check(files, 1)
        self.assertEqual(circles(out), {("x", "y")}, out)
        self.assertIn("crates/tools/src: import circle x -> y -> x", out)


class Sizes(TreeCase):
    def test_long_core_function_is_reported(self):
        files = {
            "crates/core/src/lib.rs": "mod f;\n",
            # 80 lines: allowed; 81 lines: not; braces in strings and chars do not end a body
            "crates/core/src/f.rs": fn("ok", 78)
            + "pub fn tricky() {\n    let _s = \"}\";\n    let _c = '}';\n" + "".join(f"    let _x{i} = {i};\n" for i in range(76)) + "}\n"
            + fn("too_long", 79)
            + "#[cfg(test)]\nmod tests {\n" + textwrap.indent(fn("long_test", 200), "    ") + "}\n",
        }
        out = self.check(files, 1)
        self.assertIn("fn too_long: 81 lines (> 80)", out)
        self.assertNotIn("fn ok:", out)
        self.assertIn("  80  crates/core/src/f.rs:1  fn ok", out)
        self.assertNotIn("fn tricky:", out)  # 80 lines: listed, not flagged
        self.assertIn("  80  crates/core/src/f.rs:81  fn tricky", out)
        self.assertNotIn("long_test", out)

    def test_600_lines_without_the_test_module(self):
        body = "".join(f"pub const C{i}: u32 = {i};\n" for i in range(600))
        tests = "#[cfg(test)]\nmod tests {\n" + "".join(f"    const T{i}: u32 = {i};\n" for i in range(50)) + "}\n"
        files = {
            "crates/tools/src/lib.rs": "mod ok;\nmod big;\n#[cfg(test)]\nmod tests;\n",
            "crates/tools/src/ok.rs": body + tests,
            "crates/tools/src/big.rs": body + "pub const LAST: u32 = 0;\n",
            "crates/tools/src/tests.rs": body + body,
        }
        out = self.check(files, 1)
        self.assertIn("crates/tools/src/big.rs: 601 non-test lines (> 600)", out)
        self.assertNotIn("ok.rs", out)
        self.assertNotIn("tests.rs", out)


class Commit7f6428c(unittest.TestCase):
    def test_calibration_estimator_config_circle(self):
        probe = subprocess.run(
            ["git", "-C", REPO, "cat-file", "-e", CIRCLE_COMMIT + "^{commit}"], capture_output=True
        )
        if probe.returncode != 0:
            msg = f"commit {CIRCLE_COMMIT} is not in this clone: its three-file circle is not checked"
            print(f"test_house_check.py: skip: {msg}", file=sys.stderr)
            self.skipTest(msg)
        root = tempfile.mkdtemp(prefix="house_check_7f6428c_")
        try:
            archive = subprocess.Popen(["git", "-C", REPO, "archive", CIRCLE_COMMIT], stdout=subprocess.PIPE)
            subprocess.run(["tar", "-x", "-C", root], stdin=archive.stdout, check=True)
            archive.stdout.close()
            self.assertEqual(archive.wait(), 0)
            status, out = run_check(root)
        finally:
            shutil.rmtree(root)
        self.assertEqual(status, 1, out)
        self.assertIn(("calibration", "estimator", "config"), circles(out), out)
        self.assertIn("crates/core/src: import circle calibration -> estimator -> config -> calibration", out)


if __name__ == "__main__":
    unittest.main()
