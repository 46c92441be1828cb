#!/usr/bin/env python3
"""Module cycles inside each crate of the workspace.

For every target of every package (src/lib.rs, src/main.rs, src/bin/*.rs, tests/, examples/)
it builds the module tree from the `mod` declarations (files and inline blocks), reads every path
that names something of the same crate (`use crate::...`, `use super::...`, `use self::...`, a
child module's name at the head of a `use`, and the same paths written inline in code), resolves
each through the tree and through the `pub use` re-exports on the way, and turns it into an arrow
between two siblings: for a reference from module S to module T, the arrow goes from the child of
their lowest common ancestor L that holds S to the one that holds T, where L's own items (those of
its lib.rs or mod.rs) count as one more sibling, `(self)`. A module declaration is not an arrow.
Cycles are the strongly connected components of more than one sibling at each level.

  python3 scripts/module_cycles.py            # report cycles; exit status 1 if any
  python3 scripts/module_cycles.py trainer world   # only these packages (their directories)
  python3 scripts/module_cycles.py --edges    # also print every level's arrows
  python3 scripts/module_cycles.py --no-tests # leave #[cfg(test)] modules named `tests` out

Only the standard library; a tokenizer good enough for this repository's Rust, not a parser.
"""

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SELF = "(self)"


def strip(src):
    """The source with comments, strings and char literals blanked (newlines kept)."""
    out = []
    i, n = 0, len(src)
    while i < n:
        c = src[i]
        if src.startswith("//", i):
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
                    j += 1
            out.append("\n" * src.count("\n", i, j))
            i = j
        elif c == "r" and re.match(r'r#*"', src[i:i + 40]) and not (i and (src[i - 1].isalnum() or src[i - 1] == "_")):
            m = re.match(r'r(#*)"', src[i:])
            end = '"' + m.group(1)
            j = src.find(end, i + len(m.group(0)))
            j = n if j < 0 else j + len(end)
            out.append('""' + "\n" * src.count("\n", i, j))
            i = j
        elif c == '"' or (c == "b" and src.startswith('b"', i) and not (i and src[i - 1].isalnum())):
            j = i + (2 if c == "b" else 1)
            while j < n and src[j] != '"':
                j += 2 if src[j] == "\\" else 1
            out.append('""' + "\n" * src.count("\n", i, j))
            i = j + 1
        elif c == "'":
            m = re.match(r"'(\\(x[0-9a-fA-F]{2}|u\{[0-9a-fA-F]+\}|.)|[^\\'])'", src[i:])
            if m:
                out.append("' '")
                i += len(m.group(0))
            else:
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def parse_use_tree(text):
    """`a::b::{c, d::e as f, self}` -> [(['a','b','c'], 'c'), ...]: (path, the name it binds)."""
    text = re.sub(r"\s+", "", text)
    results = []

    def walk(prefix, s):
        # split s at top-level commas
        parts, depth, cur = [], 0, ""
        for ch in s:
            if ch == "{":
                depth += 1
            elif ch == "}":
                depth -= 1
            if ch == "," and depth == 0:
                parts.append(cur)
                cur = ""
            else:
                cur += ch
        if cur:
            parts.append(cur)
        for p in parts:
            if not p:
                continue
            if "{" in p:
                head, rest = p.split("{", 1)
                head = [x for x in head.split("::") if x]
                walk(prefix + head, rest[:-1])
                continue
            segs = [x for x in p.split("::") if x]
            if segs and segs[-1] == "self":
                segs = segs[:-1]
            full = prefix + segs
            results.append((full, full[-1] if full else None))

    walk([], text)
    return results


def use_statements(code):
    """Yields (is_pub, tree text, offset) for every `use` statement."""
    for m in re.finditer(r"(?<![A-Za-z0-9_])(pub(?:\s*\([^)]*\))?\s+)?use\s+([^;]+);", code):
        tree = m.group(2)
        tree = re.sub(r"\s+as\s+[A-Za-z_][A-Za-z0-9_]*", lambda a: "@AS@" + a.group(0).split()[-1], tree)
        yield bool(m.group(1)), tree, m.start()


class Module:
    def __init__(self, path, file):
        self.path = path  # tuple of names from the crate root
        self.file = file
        self.children = {}
        self.reexports = {}  # name -> absolute path (list)
        self.refs = []  # absolute paths (lists) this module names


def file_dir(file, is_root_or_mod):
    return file.parent if is_root_or_mod else file.parent / file.stem


def scan(mod, code, is_root_or_mod, modules, pending):
    """Reads declarations, inline modules, uses and inline paths of one file's code."""
    # inline module blocks: find `mod name {` and their extents by brace matching
    blocks = []  # (start, end, name)
    for m in re.finditer(r"(?<![A-Za-z0-9_])mod\s+([A-Za-z_][A-Za-z0-9_]*)\s*([;{])", code):
        name, kind = m.group(1), m.group(2)
        if kind == ";":
            pending.append((mod, name, file_dir(mod.file, is_root_or_mod)))
        else:
            depth, j = 1, m.end()
            while j < len(code) and depth:
                if code[j] == "{":
                    depth += 1
                elif code[j] == "}":
                    depth -= 1
                j += 1
            blocks.append((m.end(), j, name, m.start()))

    # the (inline) module an offset of the file lies in
    def module_at(offset):
        chain = []
        for start, end, name, _ in sorted(blocks):
            if start <= offset < end:
                chain.append(name)
        m = mod
        for name in chain:
            key = name
            if key not in m.children:
                child = Module(m.path + (name,), m.file)
                m.children[key] = child
                modules.append(child)
            m = m.children[key]
        return m

    for _, _, name, off in blocks:
        module_at(off + 1 + len(name) + 5)

    spans = []
    for is_pub, tree, off in use_statements(code):
        spans.append((off, off + len(tree) + 5))
        here = module_at(off)
        for segs, _ in parse_use_tree(tree):
            alias = None
            if segs and "@AS@" in segs[-1]:
                last, alias = segs[-1].split("@AS@")
                segs = segs[:-1] + [last]
            if not segs or segs[0] in ("std", "core", "alloc"):
                continue
            here.refs.append(("use", segs))
            if is_pub and segs[-1] != "*":
                here.reexports[alias or segs[-1]] = ("rel", here, segs)

    for m in re.finditer(r"(?<![A-Za-z0-9_:$])((?:crate|super|self)(?:::[A-Za-z_][A-Za-z0-9_]*)+)", code):
        off = m.start()
        if any(a <= off < b for a, b in spans):
            continue
        segs = m.group(1).split("::")
        module_at(off).refs.append(("path", segs))


def absolute(here, segs, crate_root):
    """A path as written in module `here` -> absolute list from the crate root, or None if it
    leaves the crate."""
    segs = list(segs)
    if segs[0] == "crate":
        return segs[1:]
    if segs[0] in ("super", "self"):
        base = list(here.path)
        while segs and segs[0] in ("super", "self"):
            if segs[0] == "super":
                base = base[:-1]
            segs = segs[1:]
        return base + segs
    # uniform paths: a child module (or a re-export) of this module at the head
    if segs[0] in here.children or segs[0] in here.reexports:
        return list(here.path) + segs
    return None


def resolve(root, path, seen=None):
    """An absolute path -> the module (tuple) it lands in."""
    seen = seen or set()
    m = root
    for i, seg in enumerate(path):
        if seg == "*":
            break
        if seg in m.children:
            m = m.children[seg]
            continue
        if seg in m.reexports and (m.path, seg) not in seen:
            _, where, segs = m.reexports[seg]
            target = absolute(where, segs, root)
            if target is not None:
                return resolve(root, target + path[i + 1:], seen | {(m.path, seg)})
        break
    return m.path


def build(target_file):
    root = Module((), target_file)
    modules = [root]
    pending = []
    todo = [(root, True)]
    while todo:
        mod, is_root_or_mod = todo.pop()
        code = strip(mod.file.read_text())
        scan(mod, code, is_root_or_mod, modules, pending)
        while pending:
            parent, name, d = pending.pop()
            for cand, rm in ((d / f"{name}.rs", False), (d / name / "mod.rs", True)):
                if cand.exists():
                    child = Module(parent.path + (name,), cand)
                    parent.children[name] = child
                    modules.append(child)
                    todo.append((child, rm))
                    break
    return root, modules


def edges_of(root, modules, no_tests):
    levels = {}  # L path -> {(a, b): [example]}
    for mod in modules:
        if no_tests and "tests" in mod.path:
            continue
        for kind, segs in mod.refs:
            path = absolute(mod, segs, root)
            if path is None:
                continue
            t = resolve(root, path)
            s = mod.path
            k = 0
            while k < len(s) and k < len(t) and s[k] == t[k]:
                k += 1
            lca = s[:k]
            a = s[k] if k < len(s) else SELF
            b = t[k] if k < len(t) else SELF
            if a == b:
                continue
            if no_tests and (b == "tests" or a == "tests"):
                continue
            levels.setdefault(lca, {}).setdefault((a, b), []).append(
                f"{'::'.join(s) or 'crate'} -> {'::'.join(segs)}")
    return levels


def sccs(nodes, edges):
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for (x, w) in edges:
            if x != v:
                continue
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(comp)

    for v in sorted(nodes):
        if v not in index:
            strong(v)
    return [c for c in out if len(c) > 1]


def targets(only):
    for cargo in sorted(ROOT.glob("*/Cargo.toml")):
        pkg = cargo.parent
        if "[package]" not in cargo.read_text() or pkg.name == "target":
            continue
        if only and pkg.name not in only:
            continue
        files = []
        for rel in ("src/lib.rs", "src/main.rs"):
            if (pkg / rel).exists():
                files.append(pkg / rel)
        files += sorted((pkg / "src" / "bin").glob("*.rs")) if (pkg / "src" / "bin").exists() else []
        for d in ("tests", "examples", "benches"):
            base = pkg / d
            if base.exists():
                files += sorted(base.glob("*.rs"))
                files += sorted(base.glob("*/main.rs"))
        # targets named in the manifest (`path = "..."` of [lib], [[bin]], [[test]], ...)
        files += [pkg / p for p in re.findall(r'^path\s*=\s*"([^"]+\.rs)"', cargo.read_text(), re.M)]
        for f in files:
            yield pkg.name, f


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--edges", action="store_true", help="print every level's arrows")
    ap.add_argument("--no-tests", action="store_true", help="leave `mod tests` blocks out")
    ap.add_argument("packages", nargs="*", help="package directories (default: every one)")
    args = ap.parse_args()
    found = 0
    seen_files = set()
    for pkg, f in targets(set(args.packages)):
        f = f.resolve()
        if f in seen_files or not f.exists():
            continue
        seen_files.add(f)
        root, modules = build(f)
        if len(modules) == 1 and not root.refs:
            continue
        levels = edges_of(root, modules, args.no_tests)
        rel = f.relative_to(ROOT)
        for lca, edges in sorted(levels.items()):
            nodes = {a for a, _ in edges} | {b for _, b in edges}
            where = f"{rel} :: {'::'.join(lca) or 'crate'}"
            if args.edges:
                print(f"{where}: " + ", ".join(f"{a}->{b}" for a, b in sorted(edges)))
            for comp in sccs(nodes, edges):
                found += 1
                print(f"CYCLE in {where}: {' <-> '.join(sorted(comp))}")
                for (a, b), ex in sorted(edges.items()):
                    if a in comp and b in comp:
                        print(f"    {a} -> {b}: {ex[0]}" + (f" (+{len(ex) - 1} more)" if len(ex) > 1 else ""))
    if found:
        print(f"{found} cycle(s)")
        return 1
    print(f"no module cycles in {len(seen_files)} targets")
    return 0


if __name__ == "__main__":
    sys.exit(main())
