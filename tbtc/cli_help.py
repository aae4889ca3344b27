"""What ``tbtc --help`` says, the option types that check values, how the commands print a
number (:func:`shown`, :func:`json_number`), and library phrases as flags.

The library speaks Python in its messages (``pass method="landmark"``); :func:`to_flags`
rewrites the keyword arguments that are also options of the command into flags
(``pass --method landmark``), so a CLI user reads the names he types.

>>> to_flags('pass allow_out_of_bounds=True, or use solver="gurobi"')
'pass --allow-out-of-bounds, or use --solver gurobi'
"""
from __future__ import annotations

import argparse
import math
import re
import textwrap

from tbtc.exit_status import TABLE

__all__ = ["HelpFormatter", "to_flags", "positive_float", "positive_int", "whole_number", "shown",
           "json_number", "DESCRIPTIONS", "EPILOGS", "MODEL_HELP", "MODELS", "MAIN_EPILOG"]

# keyword arguments of the library that are options of the command, under the same name
_OPTIONS = ("allow_out_of_bounds", "free_start", "tree", "method", "metric", "solver", "margin",
            "time_limit", "jobs", "length", "model", "alternatives", "segments", "include",
            "engine", "address", "signals")
_KEYWORD = re.compile(r"\b(" + "|".join(_OPTIONS) + r")=(True\b|\"[^\"]*\"|'[^']*'|[A-Z][A-Z_]*\b"
                      r"|-?\d[\w.+-]*)")


def _flag(match: re.Match[str]) -> str:
    flag = "--" + match.group(1).replace("_", "-")
    value = match.group(2)
    if value == "True":
        return flag
    shown = f"{flag} {value.strip(chr(34) + chr(39))}"
    # the command also searches TBT_PATH, which the library does not read
    return f"{shown} or TBT_PATH" if match.group(1) == "include" else shown


def to_flags(text: str) -> str:
    """``name=value`` keyword arguments that are also options, written as ``--name value``."""
    return _KEYWORD.sub(_flag, text)


class HelpFormatter(argparse.HelpFormatter):
    """Wraps each line of a text on its own, keeping its indentation: paragraphs and
    indented lists (the ``--model`` forms, the exit-status table) stay as written."""

    def _lines(self, text: str, width: int) -> list[str]:
        out: list[str] = []
        for line in text.splitlines():
            indent = line[:len(line) - len(line.lstrip())]
            out += textwrap.wrap(line, width, subsequent_indent=indent + "  " if indent else "",
                                 break_long_words=False, break_on_hyphens=False) or [""]
        return out

    def _split_lines(self, text: str, width: int) -> list[str]:
        return self._lines(text, width)

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return "\n".join(indent + line for line in self._lines(text, width - len(indent)))


# ------------------------------------------------------------------ option types
def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; write e.g. 0.5") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0; write e.g. 0.5")
    return v


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number; write e.g. 4") \
            from None


def positive_int(text: str) -> int:
    """An argparse type: a whole number >= 1."""
    v = _integer(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text} must be a whole number >= 1; write e.g. 4")
    return v


def whole_number(text: str) -> int:
    """An argparse type: a whole number >= 0."""
    v = _integer(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text} must be a whole number >= 0; write e.g. 2")
    return v


def shown(v: float) -> str:
    """A robustness as the commands print it: six significant digits, ``inf``/``-inf``."""
    return "inf" if v == math.inf else "-inf" if v == -math.inf else f"{v:.6g}"


def json_number(v: float) -> float | str:
    """A robustness in JSON output: the number, or "inf"/"-inf" (JSON has no infinities)."""
    return float(v) if math.isfinite(v) else shown(v)


# ------------------------------------------------------------------ texts
MAIN_EPILOG = ("Run `tbtc COMMAND --help` for a command's options and output.\n\n" + TABLE)

MODEL_HELP = ("the dynamics the repaired trace follows: grid:MAP, integrator:v=..,dt=.., "
              "dubins:v=..,w=..,dt=.. or lti:FILE; every key is listed under models below")

MODELS = """models (--model):
  grid:MAP[,stay=false][,signals=x+y]  a grid world read from the file MAP: rows of 0 (free) and 1 (obstacle), x = column, y = row, origin top-left; each step moves to one of the 4 neighbours, or stays (unless stay=false); signals names the two governed signals (default x+y)
  integrator:v=SPEED,dt=STEP[,signals=x+y]  |p[t+1] - p[t]| <= v*dt on each governed signal (v >= 0, dt > 0)
  dubins:v=V,w=W,dt=DT[,signals=x+y,heading=COL,steer=RAD,reverse=true,exact=true]  a Dubins car (speed V, turn rate W, step DT s; each key in [...] optional) that keeps the recording's headings (the column heading=COL, default `heading`, else estimated from the positions, with turn rate <= w) and chooses its speed in [0, v]; with steer=RAD it may also turn up to RAD radians away from them (the car linearized around the recording); with reverse=true its speed is in [-v, v] (it may back up); with exact=true (needs steer and the heading column) the repair follows the car itself, not its linearization: each LP is linearized around the last rollout, the repaired trace is an exact rollout and its heading column is rewritten
  lti:FILE.json|FILE.npz  x[t+1] = A x[t] + B u[t] with u_min <= u[t] <= u_max, read from {"signals": [n names], "A": n x n, "B": n x m, "u_min": [m], "u_max": [m]}, all finite numbers"""

DESCRIPTIONS = {
    "check": "Check .tbt files. Prints `FILE: ok (N signals; trees: ...)` per valid file; "
             "errors go to stderr as FILE:LINE:COL: error: MESSAGE, the source line and a "
             "caret.",
    "fmt": "Print .tbt files in canonical form on stdout, check that they are (--check), or "
           "rewrite them in place (--write).",
    "eval": "The robustness ρ of a trace on a tree over the whole trace. Prints `TREE: "
            "robustness R (satisfied|violated) on N samples`; with --segments, a table of "
            "node, segment [lower, upper] and robustness (the witness segmentation); with "
            "--json, one object {tree, length, robustness, satisfied, segments}, where "
            "robustness is a number or \"inf\"/\"-inf\". A trace is CSV with a header, NPZ, "
            "JSON or JSON lines.",
    "monitor": "Robustness of the prefix after every row of a live trace, one line per row "
               "as each row arrives. Output, comma-separated, after a header line: `k,ρ` "
               "(header k,rho) where k is the 0-based sample number and ρ the robustness of "
               "samples 0..k; `k,t,ρ` when the rows have a t or time column; with --verdict "
               "`k,ρ,verdict,lo,hi`, where verdict is satisfied, violated or undecided and "
               "[lo, hi] bounds ρ of every continuation of the trace. --output-format jsonl "
               "prints one object per row instead: {k, t, rho, verdict, interval}. With the "
               "spec's period, a time column must step by it: a gap is an error, or with "
               "--on-gap hold the last sample is repeated at each missing instant; time going "
               "backwards is an error. --checkpoint FILE saves the monitor every --every N "
               "samples and at the end, and resumes from FILE. A bad row stops the stream "
               "with its row number, after every earlier row is answered.",
    "repair": "The closest trace that satisfies the tree with ρ >= margin and follows the "
              "dynamics (--model), found by a MILP (or LP) and checked by the evaluator. "
              "Signals the model does not govern stay as recorded. Given a folder, repairs "
              "every trace file in it in worker processes, writes each into --out, shows "
              "progress on stderr and prints a summary table: repaired, unchanged, failed, "
              "median and 95th-percentile time. One file prints `FILE: STATUS; robustness "
              "BEFORE -> AFTER; cost C; T s`.",
    "compile": "Generate code from a spec: a standalone Python module (python: "
               "robustness(trace) and a Monitor, numpy only), a gymnasium reward wrapper "
               "(gym), the checked IR as JSON (json), or the robustness-maximising MILP over "
               "--length steps under --model (mps, lp) for any solver.",
    "lsp": "Run the language server on stdin/stdout, for an editor to start (diagnostics, "
           "hover, go to definition, references, rename, formatting, completion, symbols, "
           "semantic tokens; editors/vscode/README.md). Imports may also read the folders "
           "of TBT_PATH. Needs the lsp extra: pip install 'tbtc[lsp]'.",
}

EPILOGS = {
    "eval": "--check makes a violated tree exit 3, for scripts and CI.\n\n" + TABLE,
    "repair": MODELS + "\n\nA folder exits with the worst status of its files: a bug (4), "
              "then bad input (1), then usage (2), then no repair (3).\n\n" + TABLE,
    "compile": MODELS + "\n\n" + TABLE,
}
