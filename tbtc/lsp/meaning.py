"""Each operator's meaning in one line, as hover shows it (docs/language.md §4-6 in full)."""
from __future__ import annotations

from tbtc.syntax import ast as A

__all__ = ["MEANING", "node_matches"]

_TREES = {
    "seq": "seq(T1, ..., Tn): T1 on a first part of the segment, then the rest on the "
           "remainder (the best split)",
    "fallback": "fallback(T1, ..., Tn): some child, starting anywhere in the segment and "
                "running to its end",
    "par": "par[M](T1, ..., Tn): at least M children, each on the whole segment (the M-th "
           "largest robustness)",
    "timeout": "timeout[t](T): T on the first t samples of the segment",
    "repeat": "repeat[a, b](T): between a and b consecutive repetitions of T",
    "leaf": "leaf(φ): the formula φ on the segment alone",
}
_FORMULAS = {
    "G": "G[a, b] φ, always: φ holds at every sample i in [a, b] from now (min)",
    "F": "F[a, b] φ, eventually: φ holds at some sample i in [a, b] from now (max)",
    "U": "φ U[a, b] ψ, until: ψ at some i in [a, b], and φ at every sample before i",
    "X": "X φ, next: φ from the next sample on",
    "not": "not φ: −ρ(φ)",
    "and": "φ and ψ: both hold (min)",
    "or": "φ or ψ: one holds (max)",
    "implies": "φ implies ψ: max(−ρ(φ), ρ(ψ))",
    "iff": "φ iff ψ: both implications (min of the two)",
    "true": "the formula that always holds (ρ = +∞)",
    "false": "the formula that never holds (ρ = −∞)",
    "inf": "an unbounded upper end of an interval",
}
_FUTURE = {     # operators other branches are adding; described once the grammar has them
    "Y": "Y φ, previous: φ at the previous sample",
    "O": "O[a, b] φ, once: φ held at some sample i in [a, b] before now",
    "H": "H[a, b] φ, historically: φ held at every sample i in [a, b] before now",
    "S": "φ S[a, b] ψ, since: ψ held at some i in [a, b] before now, and φ ever since",
    "R": "φ R[a, b] ψ, release: ψ holds until and including the first time φ does",
}
_SYNONYMS = {"always": "G", "eventually": "F", "until": "U", "next": "X", "parallel": "par",
             "previous": "Y", "once": "O", "historically": "H", "since": "S", "release": "R"}

MEANING: dict[str, str] = {**_TREES, **_FORMULAS, **_FUTURE}
MEANING.update({k: MEANING[v] for k, v in _SYNONYMS.items()})

_NODE_WORDS = {
    "seq": (A.TreeCall, A.TreeKind.SEQ), "fallback": (A.TreeCall, A.TreeKind.FALLBACK),
    "par": (A.TreeCall, A.TreeKind.PAR), "timeout": (A.TreeCall, A.TreeKind.TIMEOUT),
    "repeat": (A.TreeCall, A.TreeKind.REPEAT), "leaf": (A.TreeCall, A.TreeKind.LEAF),
    "G": (A.Temporal, A.TempKind.ALWAYS), "F": (A.Temporal, A.TempKind.EVENTUALLY),
    "U": (A.UntilNode, None), "X": (A.Unary, A.UnKind.NEXT), "not": (A.Unary, A.UnKind.NOT),
    "and": (A.Binary, A.BinKind.AND), "or": (A.Binary, A.BinKind.OR),
    "implies": (A.Binary, A.BinKind.IMPLIES), "iff": (A.Binary, A.BinKind.IFF),
}


def node_matches(node: object, word: str) -> bool:
    """Whether ``node`` is the surface node that the operator ``word`` writes."""
    want = _NODE_WORDS.get(_SYNONYMS.get(word, word))
    if want is None or not isinstance(node, want[0]):
        return False
    op = getattr(node, "kind", None) or getattr(node, "op", None)
    return want[1] is None or op is want[1]
