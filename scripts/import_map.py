#!/usr/bin/env python3
"""Print the module import graph of each Rust crate of the workspace and its cycles.

A module A depends on a module B when A names something in B through a `crate::` or
`super::` path (in a `use` item or inline); paths inside comments and string literals are
ignored, and so are edges of a module to itself (`use super::*` in an inline test module).
A parent declares, re-exports and uses its own children, so a path from a module to one of
its descendants is not an edge, however it is spelt (`self::child`, `child::`,
`super::child` from the module's inline test module, `crate::a::child` from `a`): a child
using its parent through `super::` is not a cycle. A path resolves to the deepest module file
it names: `crate::model::kernel::KernelKind` is an edge to `model::kernel`, `crate::Error` one
to the crate root, and `crate::name_enum!` (an exported macro) one to the root too. Inline
`#[cfg(test)]` modules are not skipped: their paths are edges of the file they are in, as are
a macro's `$crate::` paths.

Also reports every `.rs` source file over the line limit, outside `tests/` directories and
test-only files (`tests.rs`, `*_tests.rs`). Exits 1 if there is a cycle or an oversized file.

Usage: python3 scripts/import_map.py [--quiet] [--max-lines N]
Standard library only.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MAX_LINES = 800
# The source directories of the crates: the root package, then every workspace member.
CRATE_DIRS = ["src"] + sorted(str(p.relative_to(ROOT)) for p in ROOT.glob("crates/*/src"))

SKIP_DIRS = {"target", "results", "node_modules", "__pycache__"}
IDENT = r"[A-Za-z_][A-Za-z0-9_]*"
PATH_RE = re.compile(rf"\b(crate|super|self)((?:\s*::\s*{IDENT})+)")
USE_RE = re.compile(r"\buse\s+([^;]*);", re.S)
INLINE_MOD_RE = re.compile(rf"\bmod\s+({IDENT})\s*\{{")


# Comments, string literals (plain, byte, raw) and char literals, leftmost first: a quote
# inside a comment belongs to the comment. Nested block comments are not used in this tree.
LITERAL_RE = re.compile(
    r"//[^\n]*"
    r"|/\*[\s\S]*?\*/"
    r"|(?<![A-Za-z0-9_])b?r(#*)\"[\s\S]*?\"\1"
    r"|b?\"(?:\\[\s\S]|[^\"\\])*\""
    r"|'(?:\\u\{[0-9a-fA-F]+\}|\\.|[^\\'\n])'"
)


def strip_comments_and_strings(text: str) -> str:
    """Blanks out comments, string and char literals, keeping newlines and offsets."""
    return LITERAL_RE.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)


def expand_use_tree(tree: str) -> list[str]:
    """`a::{b, c::{d as x, e}}` -> [`a::b`, `a::c::d`, `a::c::e`]."""
    tree = re.sub(r"\s+", "", re.sub(rf"\s+as\s+{IDENT}", "", tree))

    def split_top(s: str) -> list[str]:
        parts, depth, cur = [], 0, ""
        for ch in s:
            depth += (ch == "{") - (ch == "}")
            if ch == "," and depth == 0:
                parts.append(cur)
                cur = ""
            else:
                cur += ch
        return parts + [cur] if cur else parts

    def expand(prefix: str, s: str) -> list[str]:
        brace = s.find("{")
        if brace < 0:
            return [prefix + s]
        head, inner = s[:brace], s[brace + 1:s.rfind("}")]
        return [p for part in split_top(inner) for p in expand(prefix + head, part)]

    return expand("", tree)


class Crate:
    def __init__(self, src: Path):
        self.src = src
        self.modules: dict[tuple[str, ...], Path] = {}
        self.find_modules()

    def find_modules(self) -> None:
        for path in sorted(self.src.rglob("*.rs")):
            rel = path.relative_to(self.src).with_suffix("")
            parts = rel.parts
            if parts in (("lib",), ("main",)):
                mod: tuple[str, ...] = ()
            elif parts[-1] == "mod":
                mod = parts[:-1]
            else:
                mod = parts
            # A binary next to a library: keep the library as the root.
            if mod == () and mod in self.modules and parts == ("main",):
                continue
            self.modules[mod] = path

    def resolve(self, segments: list[str]) -> tuple[str, ...]:
        """The deepest module file a module path names."""
        best: tuple[str, ...] = ()
        for k in range(1, len(segments) + 1):
            if tuple(segments[:k]) in self.modules:
                best = tuple(segments[:k])
            else:
                break
        return best

    def edges(self) -> dict[tuple[str, ...], set[tuple[str, ...]]]:
        graph: dict[tuple[str, ...], set[tuple[str, ...]]] = {m: set() for m in self.modules}
        for mod, path in self.modules.items():
            text = strip_comments_and_strings(path.read_text(encoding="utf-8"))
            for target in self.file_targets(mod, text):
                if target[: len(mod)] != mod:
                    graph[mod].add(target)
        return graph

    def file_targets(self, mod: tuple[str, ...], text: str) -> set[tuple[str, ...]]:
        # The inline-module nesting at each offset, to resolve `super::` inside `mod tests {}`.
        starts = [(m.end() - 1, m.group(1)) for m in INLINE_MOD_RE.finditer(text)]
        spans = []
        for open_at, name in starts:
            depth, j = 0, open_at
            while j < len(text):
                if text[j] == "{":
                    depth += 1
                elif text[j] == "}":
                    depth -= 1
                    if depth == 0:
                        break
                j += 1
            spans.append((open_at, j, name))

        def scope_at(offset: int) -> list[str]:
            return [name for a, b, name in spans if a < offset < b]

        targets: set[tuple[str, ...]] = set()
        paths: list[tuple[int, str]] = []
        for m in USE_RE.finditer(text):
            for p in expand_use_tree(m.group(1)):
                paths.append((m.start(), p))
        text_wo_use = USE_RE.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)
        for m in PATH_RE.finditer(text_wo_use):
            path = m.group(1) + re.sub(r"\s+", "", m.group(2))
            # `crate::name!(…)`: an exported macro lives at the crate root, whatever module
            # shares its name.
            if text_wo_use[m.end():].lstrip().startswith("!"):
                path = path.rsplit("::", 1)[0]
            paths.append((m.start(), path))
        for offset, p in paths:
            segs = [s for s in p.split("::") if s]
            if not segs or segs[0] not in ("crate", "super"):
                continue
            if segs[0] == "crate":
                resolved = self.resolve(segs[1:])
            else:
                base = list(mod) + scope_at(offset)
                while segs and segs[0] in ("self", "super"):
                    if segs[0] == "super":
                        if not base:
                            break
                        base.pop()
                    segs = segs[1:]
                full = base + segs
                resolved = self.resolve(full)
            targets.add(resolved)
        return targets


def cycles(graph: dict[tuple[str, ...], set[tuple[str, ...]]]) -> list[list[tuple[str, ...]]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict = {}
    low: dict = {}
    stack: list = []
    on_stack: set = set()
    out: list = []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def name(mod: tuple[str, ...]) -> str:
    return "::".join(mod) if mod else "(root)"


def is_test_file(path: Path) -> bool:
    rel = path.relative_to(ROOT)
    return ("tests" in rel.parts[:-1] or rel.name == "tests.rs" or rel.stem.endswith("_tests"))


def rust_files() -> list[Path]:
    """Every `.rs` file of the tree, without build output, hidden and data directories."""
    out = []
    for top, dirs, files in os.walk(ROOT):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and d not in SKIP_DIRS)
        out.extend(Path(top) / f for f in sorted(files) if f.endswith(".rs"))
    return out


def oversized(limit: int) -> list[tuple[Path, int]]:
    out = []
    for path in rust_files():
        rel = path.relative_to(ROOT)
        if is_test_file(path):
            continue
        lines = path.read_text(encoding="utf-8").count("\n")
        if lines > limit:
            out.append((rel, lines))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quiet", action="store_true", help="print only cycles and oversized files")
    ap.add_argument("--max-lines", type=int, default=MAX_LINES)
    args = ap.parse_args()

    failed = False
    total_cycles = 0
    for rel in CRATE_DIRS:
        src = ROOT / rel
        if not src.is_dir():
            continue
        crate = Crate(src)
        graph = crate.edges()
        if not args.quiet:
            print(f"# {rel}")
            for mod in sorted(graph):
                deps = ", ".join(name(d) for d in sorted(graph[mod]))
                print(f"  {name(mod)} -> {deps}" if deps else f"  {name(mod)}")
        found = cycles(graph)
        total_cycles += len(found)
        for comp in found:
            failed = True
            print(f"CYCLE in {rel}: " + " <-> ".join(name(m) for m in comp))
    big = oversized(args.max_lines)
    for path, lines in big:
        failed = True
        print(f"TOO LONG: {path}: {lines} lines (limit {args.max_lines})")
    print(f"{total_cycles} import cycle(s), {len(big)} file(s) over {args.max_lines} lines")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
