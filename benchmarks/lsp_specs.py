"""Specs of about N lines written in different ways, for the language server's benchmark
(benchmarks/lsp.py) and its incremental-check test (tests/test_lsp_recheck.py).

Each shape returns ``(text, imported)``: the document's text and the files it imports
(name -> text, to be written next to it).
"""
from __future__ import annotations

__all__ = ["SHAPES", "blocks", "small_trees", "deep_formulas", "imported", "indexed"]


def blocks(lines: int) -> tuple[str, dict[str, str]]:
    """Signals, a macro, then blocks of a comment, two lets and a tree, as people write."""
    out = ["signal x, y : real in [-10, 10]", "signal ok : bool", "const lo = 1",
           "param eps = 0.5", "let near(a, b) = abs(x - a) + abs(y - b) < eps"]
    i = 0
    while len(out) < lines - 1:
        out += [f"# block {i}",
                f"let p{i} = near({i % 7}, {i % 5}) and G[0, {i % 9 + 1}] (x > lo - {i})",
                f"let q{i} = F[{i % 3}, {i % 3 + 4}] (p{i} or ok) U[0, 5] y < {i}",
                f"tbt t{i} = seq(p{i}, fallback(q{i}, leaf(G x > -{i})), timeout[{i % 4 + 2}]"
                f"(q{i}))"]
        i += 1
    out.append("tbt main = par[1](" + ", ".join(f"t{k}" for k in range(0, i, 50)) + ")")
    return "\n".join(out) + "\n", {}


def small_trees(lines: int) -> tuple[str, dict[str, str]]:
    """One short tree a line, in chains of ten (each tree uses the one before)."""
    out = ["signal x, y : real", "signal done : bool"]
    i = 0
    while len(out) < lines:
        op = ("seq", "fallback", "par[1]")[i % 3]
        first = f"leaf(x > {i % 4})" if i % 10 == 0 else f"t{i - 1}"
        out.append(f"tbt t{i} = {op}({first}, F[0, {i % 6 + 1}] (y < {i % 11} or done))")
        i += 1
    return "\n".join(out) + "\n", {}


def deep_formulas(lines: int) -> tuple[str, dict[str, str]]:
    """Lets of formulas nested ten levels deep, each written over ten lines."""
    out = ["signal x, y, z : real in [-5, 5]", "const c = 2"]
    i = 0
    while len(out) < lines - 10:
        body = [f"let d{i} ="]
        for k in range(9):
            op = ("and", "or", "implies")[k % 3]
            body.append(f"  (G[0, {k + 1}] (x > {k} - c) {op} F[{k % 3}, {k + 3}] (y < z + {i % 7})"
                        f" {op}")
        body.append("  (z > 0)" + ")" * 9)
        out += body
        out.append(f"tbt m{i} = fallback(d{i}, leaf(X z < {i % 5}))")
        i += 1
    return "\n".join(out) + "\n", {}


def imported(lines: int) -> tuple[str, dict[str, str]]:
    """A library file of signals, consts and macros (a quarter of the lines) and a document
    that imports it and uses them."""
    lib = ["signal px, py, vx, vy : real in [-20, 20]", "signal armed : bool",
           "param margin = 0.25"]
    for k in range(lines // 8):
        lib.append(f"const r{k} = {k % 9 + 1}.5")
        lib.append(f"let inside{k}(a, b) = abs(px - a) < r{k} and abs(py - b) < r{k}")
    out = ['import "lib.tbt"']
    i = 0
    while len(out) < lines - 1:
        k = i % (lines // 8)
        out += [f"let goal{i} = inside{k}({i % 13}, {i % 7}) and (armed or vx > margin)",
                f"tbt go{i} = seq(F goal{i}, G[0, {i % 5 + 1}] (abs(vy) < r{k}))"]
        i += 1
    out.append("tbt main = par[1](" + ", ".join(f"go{k}" for k in range(0, i, 40)) + ")")
    return "\n".join(out) + "\n", {"lib.tbt": "\n".join(lib) + "\n"}


def indexed(lines: int) -> tuple[str, dict[str, str]]:
    """Indexed signals and consts, quantifiers over them, a period and timed intervals."""
    out = ["period = 0.1 s", "const K = 6", "const w[K] = [1, 2, 3, 4, 5, 6]",
           "signal x, y : real in [-3, 3]", "signal hx[K], hy[K] : real in [-3, 3]",
           "let clear(ox, oy, r) = hypot(x - ox, y - oy) > r"]
    i = 0
    while len(out) < lines - 1:
        out += [f"let safe{i} = all j in 0..K - 1: clear(hx[j], hy[j], {i % 4 + 1} * 0.1)",
                f"let near{i} = (sum j in 0..K - 1: w[j] * hx[j]) < {i % 9}",
                f"tbt s{i} = seq(G[0, {i % 3 + 1} s] safe{i}, F[0, 500 ms] near{i})"]
        i += 1
    out.append("tbt main = fallback(" + ", ".join(f"s{k}" for k in range(0, i, 60)) + ")")
    return "\n".join(out) + "\n", {}


SHAPES = {"blocks": blocks, "small trees": small_trees, "deep formulas": deep_formulas,
          "imported": imported, "indexed": indexed}
