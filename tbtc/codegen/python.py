"""Lower a spec's tree to a standalone Python module (numpy only, no tbtc import).

The module has ``robustness(trace) -> float`` (offline, exact per LANGUAGE.md
§6) and a ``Monitor`` class (``update(sample) -> float``, ``value``,
``reset()``).  The tree is unrolled into one small function per IR node; every
function computes ρ on an absolute segment [lo, hi] by the rule of §6 for its
node and memoizes it, exactly as :mod:`tbtc.eval.reference` does.  Atoms
(comparisons and bool signals) are vectorized: their values on every sample
are computed once with numpy, one assignment per expression node
(:mod:`tbtc.codegen._emitter`).  Equal sub-formulas (by value) share a function.

A chain of one associative connective (``a or b or c``: binary in the IR, so
nested as deep as it is long) is one n-ary min or max, ρ(φ1 ∨ … ∨ φk) =
max_i ρ(φi); its atoms fold into one more vectorized atom.  A link of the chain
with a second parent keeps its own function (it is read elsewhere), so the
folding visits every node once.  What still nests — ``F F … φ``, ``not not …``,
``seq(φ, seq(…))`` — recurses once per level at run time; a module that nests
deeper than ``SHALLOW`` levels evaluates on a thread with a large stack, by the
source of :mod:`tbtc.deep`, printed into the module.

Unbounded F, G and U and fallback are emitted as recursions over the segment
start (ρ(F φ, [l,u]) = max(ρ(φ, [l,u]), ρ(F φ, [l+1,u])), −∞ on the empty
segment; G with min and +∞), so all the segments that end at one sample cost
O(k) together instead of O(k²).  The monitor keeps, across updates, only the
values read on segments that end before their parent's (seq's first child,
repeat, timeout; ``ev.keep``); the rest of the memo holds segments that end at
the newest sample and is cleared at each update.  A seq, fallback or par of
such operators at the root thus costs O(k) per update.  A seq whose first child's value
is fixed after K samples (a leaf of horizon K − 1, a timeout) tries only the first K splits
one by one; the later ones are min(that value, a running max of the rest over its
start), so a chain of such children (the ship-deck approach, seq(aligned, G[0, 10] hold,
facing)) costs O(K) per segment, not O(length).  A root whose value is fixed after H + 1
samples (a leaf with a bounded formula of horizon H, a timeout) stops computing then.

>>> import tbtc
>>> spec = tbtc.loads("signal x : real\\ntbt main = seq(G[0, 1] x > 0, F x < 0)")
>>> ns = {}
>>> exec(generate_python(spec), ns)
>>> ns["robustness"]({"x": [1.0, 2.0, -3.0]})
1.0
>>> mon = ns["Monitor"]()
>>> [mon.update({"x": v}) for v in (1.0, 2.0, -3.0)]
[-inf, -inf, 1.0]
"""
from __future__ import annotations

from tbtc import ir
from tbtc.codegen._emitter import Emitter, emit_expr
from tbtc.codegen._formulas import emit_formula, interior_links
from tbtc.codegen._past import PAST_PRELUDE, emit_past
from tbtc.codegen._prelude import (PRELUDE, RUNTIME, deep_source, rules_source,
                                   sample_rules_source)
from tbtc.codegen._trees import emit_tree
from tbtc.codegen.literals import docstring
from tbtc.dag import walk
from tbtc.deep import deep_if
from tbtc.eval.nan import message_parts, nan_prone, predicates
from tbtc.limits import refuse_code_depth, refuse_long_messages
from tbtc.passes import core
from tbtc.semantics import has_past

__all__ = ["generate_python"]

EXPORTS = ("SIGNALS", "USED", "robustness", "Monitor", "NanPredicateError")


def _emit(root: ir.Tree) -> tuple[Emitter, str, int | None]:
    """Every node of ``root``, children first: (the emitter, ROOT's name, FREEZE)."""
    em = Emitter()
    folded = interior_links(root)
    frozen: dict[ir.Tree, int | None] = {}
    for node in walk(root):
        if isinstance(node, ir.TREE_TYPES):
            key = ("t", node)
            if key not in em.names:
                em.names[key], frozen[node] = emit_tree(node, em, frozen)
        elif isinstance(node, ir.FORMULA_TYPES):
            if id(node) not in folded and ("f", node) not in em.names \
                    and node not in em.atomic:
                name = emit_past(node, em) if has_past(node) else \
                    emit_formula(node, em, folded)
                if name is not None:
                    em.names[("f", node)] = name
        elif node not in em.expr:
            em.expr[node] = emit_expr(node, em)
    return em, em.tree(root), frozen[root]


def _nan_checks(tree: ir.Tree, em: Emitter, name: str) -> tuple[tuple[int, str, str], ...]:
    """(atom, text before the sample, text after) of each predicate that can be NaN, in
    the order of the NaN rule (:mod:`tbtc.eval.nan`), so the module raises tbtc's own
    message.  Samples are finite (LANGUAGE.md §7), so only NaN-prone predicates can be."""
    prone = [a for a in predicates(tree) if nan_prone(a)]
    refuse_long_messages("python", prone, name)
    return tuple((em.atom_of[a],) + message_parts(a) for a in prone)


def generate_python(spec: ir.Spec, tree: str | None = None,
                    exports: tuple[str, ...] = EXPORTS) -> str:
    """The source of a standalone module evaluating ``spec.tree(tree)`` (numpy only).

    Exports ``SIGNALS`` (declared, in order), ``USED`` (read by the tree),
    ``robustness(trace, length=None) -> float``, ``Monitor`` and ``NanPredicateError``
    (a ``ValueError``: a predicate NaN at a sample, tbtc's message).  A tree whose
    functions would nest deeper than :data:`tbtc.limits.CODEGEN_DEPTH` is refused.
    """
    name = tree or spec.default_tree_name()
    root_node = core(spec.tree(name))          # release written out: no rule of its own here
    return deep_if(root_node.depth, _generate, spec, name, root_node, exports)


def _generate(spec: ir.Spec, name: str, root_node: ir.Tree, exports: tuple[str, ...]) -> str:
    em, root, freeze = _emit(root_node)
    refuse_code_depth("python", em.depth[root], name)
    checks = _nan_checks(root_node, em, name)
    header = (docstring(f"ρ of TBT `{name}` from {spec.file or 'a spec'}, generated by tbtc; "
                        "do not edit.\n\nLANGUAGE.md §6: robustness(trace) offline, Monitor "
                        "online (after k updates,\nits value is ρ of the k-sample prefix).\n")
              + "\nfrom __future__ import annotations\n")
    consts = (f"__all__ = {list(exports)!r}\n\n"
              f"SIGNALS = {tuple(spec.signal_names)!r}\n"
              f"USED = {tuple(sorted(em.used))!r}\n"
              f"RULES = {rules_source(spec.signals)}\n"
              f"N_ATOMS = {em.n_atoms}\nFREEZE = {freeze!r}\nDEPTH = {em.depth[root]}\n"
              f"NAN_CHECKS = {checks!r}\n")
    values = ", ".join(f"a{k}" for k in range(em.n_atoms))
    atom_fn = ("\n\ndef _atoms(C):\n    \"\"\"ρ of every atom on each sample of C "
               "(arrays or one sample's scalars).\"\"\"\n"
               + "".join(f"    {line}\n" for line in em.lines)
               + f"    return [{values}]\n")
    body = "\n\n".join(em.defs)
    tables = "".join(f"{t}\n" for t in em.tables)
    return (header + PRELUDE + PAST_PRELUDE + "\n\n" + deep_source() + "\n\n" + sample_rules_source() +
            "\n\n" + consts + atom_fn + "\n\n" + body + f"\n\n{tables}ROOT = {root}\n" + RUNTIME)
