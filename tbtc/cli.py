"""The ``tbtc`` command.  Each subcommand parses its arguments, makes one library call
and prints; every :class:`TbtError` becomes a message (library phrases rewritten as
flags, :func:`tbtc.cli_help.to_flags`) and an exit status of the one table in
:mod:`tbtc.exit_status` (0 ok, 1 bad input, 2 usage, 3 the answer is no, 4 a bug,
130 interrupted), which ``--help`` prints.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
from pathlib import Path
from typing import Callable, Sequence

from tbtc import __version__  # noqa: F401
from tbtc.api import as_trace, load
from tbtc.check import check_file, read_spec
from tbtc.cli_help import (DESCRIPTIONS, EPILOGS, MAIN_EPILOG, MODEL_HELP, HelpFormatter,
                           json_number, positive_float, positive_int, shown, to_flags,
                           whole_number)
from tbtc.codegen import generate_gym, generate_json, generate_python
from tbtc.errors import TbtError, TraceError, UsageError, optional_import
from tbtc.eval.offline import evaluate, robustness_signal
from tbtc.exit_status import TABLE, ExitStatus, status_of
from tbtc.fileio import atomic_write, check_output
from tbtc.milp.compile import compile_model
from tbtc.model_syntax import parse_model
from tbtc.plot import plot_segments
from tbtc.many_cli import engine_options, is_many, minari_only, run_eval_many, \
    run_repair_many
from tbtc.repair_cli import repair_options, run_repair
from tbtc.monitor_cli import monitor_options, run_monitor
from tbtc.syntax.diagnostics import render_error
from tbtc.syntax.parser import parse
from tbtc.syntax.printer import format_module

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own errors: usage line, message, exit 2
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _report(err: TbtError) -> int:
    """Print ``err`` as the command's user reads it and return its exit status."""
    diags = tuple(dataclasses.replace(d, message=to_flags(d.message),
                                      hint=to_flags(d.hint) if d.hint else d.hint)
                  for d in err.diagnostics)
    flagged = TbtError(diags)
    print(render_error(flagged, getattr(err, "sources", {})), file=sys.stderr)
    return status_of(err)


def _input_file(path: str, what: str) -> str:
    """``path``, or a usage error when no file can be read there (same status everywhere)."""
    p = Path(path)
    if not p.exists():
        raise UsageError(f"{path}: no such {what} file", None, "check the path")
    if p.is_dir():
        raise UsageError(f"{path}: is a folder, not a {what} file", None, "pass one file")
    if not os.access(p, os.R_OK):
        raise UsageError(f"{path}: no permission to read it")
    return path


def _params(defs: Sequence[str]) -> dict[str, float]:
    out: dict[str, float] = {}
    for d in defs or ():
        name, eq, value = d.partition("=")
        if not eq or not name.strip():
            raise UsageError(f"-D expects name=value, got {d!r}", None, "e.g. -D eps=0.3")
        try:
            v = float(value)
        except ValueError:
            raise UsageError(f"-D {name}: {value!r} is not a number", None, "e.g. -D eps=0.3") \
                from None
        if not math.isfinite(v):
            raise UsageError(f"-D {name}: the value must be finite, not {value}")
        out[name.strip()] = v
    return out


def _search_path(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--include", action="append", default=[], metavar="DIR",
                        help="also let imports read .tbt files in DIR (repeatable; after them, "
                             "the folders of the TBT_PATH environment variable); by default "
                             "imports are confined to the spec's own folder")


def _include(args) -> list[str]:
    """--include folders, then TBT_PATH's: the only places besides a spec's folder that its
    imports may read."""
    env = os.environ.get("TBT_PATH", "")
    return [*args.include, *(d for d in env.split(os.pathsep) if d)]


# ------------------------------------------------------------------ check
def cmd_check(args) -> int:
    status = 0
    for f in args.files:
        try:
            spec = check_file(f, include=_include(args))
        except TbtError as err:
            status = max(status, _report(err))
            continue
        trees = ", ".join(spec.trees) or "no trees"
        print(f"{f}: ok ({len(spec.signals)} signal{'s' if len(spec.signals) != 1 else ''}; "
              f"trees: {trees})")
    return status


# ------------------------------------------------------------------ fmt
def cmd_fmt(args) -> int:
    status = 0
    for f in args.files:
        path = Path(f)
        try:
            text = read_spec(path)
        except UsageError as err:
            status = max(status, _report(err))
            continue
        try:
            out = format_module(parse(text, f))
        except TbtError as err:
            err.sources = {f: text}  # type: ignore[attr-defined]
            status = max(status, _report(err))
            continue
        if args.check:
            if out != text:
                print(f"{f}: would be reformatted", file=sys.stderr)
                status = max(status, 1)
        elif args.write:
            if out != text:
                atomic_write(path, out)
                print(f"{f}: reformatted")
        else:
            sys.stdout.write(out)
    return status


# ------------------------------------------------------------------ lsp
_LSP_DEPENDENCIES = ("pygls", "lsprotocol", "cattrs", "attrs")


def cmd_lsp(args) -> int:
    # the server's module loads pygls and lsprotocol (~0.3 s, optional): only `tbtc lsp`
    server = optional_import("tbtc.lsp.server", "`tbtc lsp` needs pygls and lsprotocol",
                             "install the language server's extra: pip install 'tbtc[lsp]'",
                             roots=_LSP_DEPENDENCIES)
    return server.serve()


# ------------------------------------------------------------------ eval
def cmd_eval(args) -> int:
    if is_many(args.trace):
        if args.plot is not None or args.segments or args.alternatives:
            raise UsageError("--plot, --segments and --alternatives are for one trace",
                             None, "evaluate that episode's trace file alone")
        return run_eval_many(args, _params(args.define), _include(args))
    if args.out is not None or args.engine != "local":
        raise UsageError("--out and --engine are for a folder or minari:ID", None,
                         "evaluate one trace without them")
    minari_only(args)
    if args.plot is not None:
        check_output(args.plot)
    spec = load(args.spec, _params(args.define), _include(args))
    tree_name = args.tree or spec.default_tree_name()
    tree = spec.tree(tree_name)
    trace = as_trace(spec, _input_file(args.trace, "trace"),
                     allow_out_of_bounds=args.allow_out_of_bounds)
    if trace.length == 0:
        raise TraceError("the trace has no samples", file=args.trace,
                         hint="a trace needs at least one row (after the CSV header)")
    want_segments = args.segments or args.json or args.plot is not None
    res = evaluate(tree, trace, trace.length, segments=want_segments,
                   alternatives=args.alternatives)
    signal = robustness_signal(tree, trace, trace.length) \
        if args.signal or args.plot is not None else None
    if args.plot is not None:
        plot_segments(spec, trace, res, args.plot, title=f"{Path(args.spec).name}: {tree_name}",
                      signal=signal)
    if args.signal and not args.json:
        print("i,rho")
        print("\n".join(f"{i},{float(v)!r}" for i, v in enumerate(signal)))
        return _verdict_status(args, res.robustness)
    if args.json:
        obj = {"tree": tree_name, "length": trace.length, "robustness": json_number(res.robustness),
               "satisfied": bool(res.robustness > 0),
               "segments": [_segment_json(s) for s in res.segments]}
        if args.signal:
            obj["signal"] = [json_number(v) for v in signal]
        if args.alternatives:
            obj["alternatives"] = [[_segment_json(s) for s in alt] for alt in res.alternatives]
        print(json.dumps(obj, allow_nan=False))   # NaN is not JSON; the NaN rule keeps it out
        return _verdict_status(args, res.robustness)
    verdict = "satisfied" if res.robustness > 0 else "violated"
    print(f"{tree_name}: robustness {shown(res.robustness)} ({verdict}) on {trace.length} "
          f"samples")
    if args.segments:
        _print_segments(res.segments)
    for k, alt in enumerate(res.alternatives, 1):
        print(f"\nalternative {k}:")
        _print_segments(alt)
    if args.plot is not None:
        print(f"plot written to {args.plot}")
    return _verdict_status(args, res.robustness)


def _verdict_status(args, robustness: float) -> int:
    """``--check``: a violated tree (ρ <= 0) is the answer no."""
    return ExitStatus.NEGATIVE if args.check and not robustness > 0 else ExitStatus.OK


def _segment_json(s) -> dict:
    return {"node": s.node, "lower": int(s.lower), "upper": int(s.upper),
            "robustness": json_number(s.robustness)}


def _print_segments(segments) -> None:
    rows = [(s.node, f"[{s.lower}, {s.upper}]", shown(s.robustness)) for s in segments]
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in
              enumerate(("node", "segment", "robustness"))]
    print(f"{'node':<{widths[0]}}  {'segment':<{widths[1]}}  {'robustness':>{widths[2]}}")
    for r in rows:
        print(f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:>{widths[2]}}")


# ------------------------------------------------------------------ monitor
def cmd_monitor(args) -> int:
    spec = load(args.spec, _params(args.define), _include(args))
    source = "<stdin>" if args.trace in (None, "-") else _input_file(args.trace, "trace")
    try:
        stream = sys.stdin if source == "<stdin>" else open(source, encoding="utf-8", newline="")
    except OSError as err:
        raise UsageError(f"{source}: cannot read it ({err.strerror})") from None
    return run_monitor(spec, args, source, stream)


# ------------------------------------------------------------------ repair
def cmd_repair(args) -> int:
    _input_file(args.spec, "spec")
    if args.trace.startswith("minari:") or (args.engine == "ray" and Path(args.trace).is_dir()):
        return run_repair_many(args, _params(args.define), args.include, repair_options(args))
    minari_only(args)
    if not Path(args.trace).is_dir():
        _input_file(args.trace, "trace")
    return run_repair(args, _params(args.define))


# ------------------------------------------------------------------ compile
def cmd_compile(args) -> int:
    spec = load(args.spec, _params(args.define), _include(args))
    target = args.target
    if target in ("python", "gym", "json"):
        text = {"python": lambda: generate_python(spec, args.tree),
                "gym": lambda: generate_gym(spec, args.tree),
                "json": lambda: generate_json(spec)}[target]()
        if args.output in (None, "-"):
            sys.stdout.write(text)
        else:
            out = check_output(args.output)
            atomic_write(out, text)
            print(f"wrote {out} ({target})", file=sys.stderr)
        return 0
    return _compile_milp(spec, args)


def _compile_milp(spec, args) -> int:
    if args.output in (None, "-"):
        raise UsageError(f"--target {args.target} needs -o FILE")
    if args.length is None or args.model is None:
        raise UsageError(f"--target {args.target} needs --length N and --model MODEL",
                         None, "e.g. --length 50 --model grid:examples/maps/grid10.txt")
    check_output(args.output)
    compile_model(spec, args.tree, parse_model(args.model), args.length, args.output,
                  args.target)
    print(f"wrote {args.output} ({args.target})", file=sys.stderr)
    return 0


# ------------------------------------------------------------------ main
def _command(sub, name: str, summary: str) -> argparse.ArgumentParser:
    return sub.add_parser(name, help=summary, description=DESCRIPTIONS[name],
                          epilog=EPILOGS.get(name, TABLE),
                          formatter_class=HelpFormatter)


def _spec_options(c: argparse.ArgumentParser, verb: str) -> None:
    c.add_argument("spec", metavar="SPEC", help="the .tbt file")
    c.add_argument("--tree", metavar="NAME",
                   help=f"which tbt to {verb} (default: main, else the only one)")
    c.add_argument("-D", dest="define", action="append", metavar="NAME=VALUE",
                   help="override a param of the spec, e.g. -D eps=0.3 (repeatable)")


def _build() -> argparse.ArgumentParser:
    p = _Parser(prog="tbtc", description="Temporal Behavior Trees: check specs, score and "
                "monitor traces, repair demonstrations, generate code.", epilog=MAIN_EPILOG,
                formatter_class=HelpFormatter)
    p.add_argument("--version", action="version", version=f"tbtc {__version__}",
                   help="print the version and exit")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    c = _command(sub, "check", "check .tbt files; errors as FILE:LINE:COL")
    c.add_argument("files", nargs="+", metavar="FILE", help=".tbt files to check")
    _search_path(c)
    c.set_defaults(func=cmd_check)

    f = _command(sub, "fmt", "print .tbt files in canonical form")
    f.add_argument("files", nargs="+", metavar="FILE", help=".tbt files to format")
    g = f.add_mutually_exclusive_group()
    g.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 if a file is not in canonical form")
    g.add_argument("--write", action="store_true", help="rewrite files in place (atomically)")
    f.set_defaults(func=cmd_fmt)

    e = _command(sub, "eval", "robustness of a trace (CSV, NPZ, JSON, JSON lines)")
    _spec_options(e, "evaluate")
    e.add_argument("trace", metavar="TRACE",
                   help="the trace: .csv (with a header), .npz, .json, .jsonl or .ndjson; or "
                        "a folder of them, or minari:ID (a local Minari dataset): one line "
                        "per episode, then a summary")
    e.add_argument("--json", action="store_true",
                   help="one JSON object on stdout: tree, length, robustness, satisfied, "
                        "segments")
    e.add_argument("--segments", action="store_true",
                   help="also print the witness segmentation (node, segment, robustness)")
    e.add_argument("--alternatives", type=whole_number, default=0, metavar="K",
                   help="also the K next-best segmentations (default 0)")
    e.add_argument("--allow-out-of-bounds", action="store_true",
                   help="accept values outside the declared signal bounds")
    e.add_argument("--signal", action="store_true",
                   help="write the robustness signal instead: rows `i,rho`, rho the tree's "
                        "value on the suffix [i, n-1] (a formula: its value at position i); "
                        "with --json, as the list \"signal\"")
    e.add_argument("--plot", metavar="PNG",
                   help="write a plot of the signals with the leaf segments and, below, the "
                        "robustness signal with its violated stretches (.png, .pdf, .svg)")
    e.add_argument("--check", action="store_true",
                   help="exit 3 when the tree is violated (robustness <= 0)")
    engine_options(e, repair=False)
    _search_path(e)
    e.set_defaults(func=cmd_eval)

    m = _command(sub, "monitor", "robustness of the prefix after every row of a live trace")
    _spec_options(m, "monitor")
    monitor_options(m)
    _search_path(m)
    m.set_defaults(func=cmd_monitor)

    r = _command(sub, "repair", "the closest trace that satisfies the spec (MILP/LP)")
    _spec_options(r, "satisfy")
    r.add_argument("trace", metavar="TRACE|DIR", help="a trace file, a folder of them, or "
                   "minari:ID (a local Minari dataset, repaired into --out minari:NEW_ID)")
    r.add_argument("--model", required=True, metavar="MODEL", help=MODEL_HELP)
    r.add_argument("--out", required=True, metavar="OUT",
                   help="output file in the input's format, or an existing folder to write "
                        "it into under the input's name; for DIR, the folder of the outputs "
                        "(created if missing). An input is never overwritten")
    r.add_argument("--method", choices=("auto", "milp", "landmark"), default="auto",
                   help="auto: on a grid the exact optimum (a shortest path through cells × "
                        "the spec's automaton, no solver); on a continuous model a verified "
                        "landmark LP, then the MILP improving on it for a short budget or "
                        "until --time-limit, with the proven bound printed. milp: search "
                        "every discrete choice (optimal up to the solver's gap; minutes on "
                        "long continuous demos). landmark: fix the choices from the recorded "
                        "trace's witness segmentations, an LP, fast and possibly costlier; "
                        "status 'stalled' when its LP, re-linearized, stops making progress "
                        "(default auto)"),
    r.add_argument("--metric", choices=("l1", "linf", "l2"), default="l1",
                   help="the distance to the recording: l1 = sum of |change| over samples and "
                        "signals, linf = sum over samples of the largest |change|, l2 = sum of "
                        "squares (HiGHS: only with --method landmark on real signals) "
                        "(default l1)")
    r.add_argument("--solver", choices=("highs", "gurobi"), default="highs",
                   help="the MILP solver: highs (bundled) or gurobi (needs gurobipy and a "
                        "licence) (default highs)")
    r.add_argument("--time-limit", type=positive_float, metavar="S",
                   help="seconds per trace: the repair stops within it and keeps the best "
                        "verified trace found so far (reported with its gap to the proven "
                        "bound), else 'time limit' (default: none)")
    r.add_argument("--margin", type=positive_float, metavar="DELTA",
                   help="the robustness the repaired trace must reach, a finite number > 0 "
                        "(default 0.001)")
    r.add_argument("--free-start", action="store_true",
                   help="let the first sample move too (default: it stays as recorded)")
    r.add_argument("--jobs", type=positive_int, default=None, metavar="N",
                   help="worker processes for a folder (default: one per CPU)")
    r.add_argument("--allow-out-of-bounds", action="store_true",
                   help="accept input values outside the declared signal bounds")
    engine_options(r, repair=True)
    _search_path(r)
    r.set_defaults(func=cmd_repair)

    c = _command(sub, "compile", "generate code (python, gym, json) or a MILP (mps, lp)")
    _spec_options(c, "compile")
    c.add_argument("--target", required=True, choices=("python", "gym", "json", "mps", "lp"),
                   help="python: a standalone module; gym: a reward wrapper; json: the IR; "
                        "mps, lp: the MILP for any solver")
    c.add_argument("-o", "--output", metavar="FILE",
                   help="output file, written atomically (default: stdout; mps and lp need one)")
    c.add_argument("--length", type=positive_int, metavar="N",
                   help="trace length, a whole number >= 1 (mps, lp)")
    c.add_argument("--model", metavar="MODEL", help="dynamics model (mps, lp), as for repair")
    _search_path(c)
    c.set_defaults(func=cmd_compile)

    s = _command(sub, "lsp", "run the language server on stdin/stdout (for editors)")
    s.set_defaults(func=cmd_lsp)
    return p


def _tolerant_stdout() -> None:
    # a file name that is not UTF-8 (lone surrogates in Python) is printed as its bytes, as
    # ls does, instead of failing in the middle of the output
    out = sys.stdout
    if out is sys.__stdout__ and getattr(out, "errors", None) == "strict" and \
            hasattr(out, "reconfigure"):
        out.reconfigure(errors="surrogateescape")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns its exit status (:mod:`tbtc.exit_status`), never raises."""
    parser = _build()
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:            # --help, --version, or a usage error (printed)
        return int(done.code or 0) if not isinstance(done.code, str) else ExitStatus.USAGE
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return ExitStatus.USAGE
    func: Callable[[argparse.Namespace], int] = args.func
    _tolerant_stdout()
    try:
        return int(func(args))
    except TbtError as err:
        return _report(err)
    except KeyboardInterrupt:
        print("tbtc: interrupted", file=sys.stderr)
        return ExitStatus.INTERRUPTED
    except BrokenPipeError:
        return ExitStatus.OK
    except MemoryError:
        print("tbtc: error: out of memory; try a shorter trace or a smaller spec",
              file=sys.stderr)
        return ExitStatus.BAD_INPUT
    except RecursionError:                # a walk the deep thread does not cover: too deep
        print("tbtc: error: spec too large: it nests deeper than tbtc can walk here; split "
              "long chains and deep nesting into named lets", file=sys.stderr)
        return ExitStatus.BAD_INPUT
    except Exception as err:              # a bug: one paragraph, not a traceback
        if os.environ.get("TBTC_DEBUG"):
            raise
        print(f"tbtc: internal error: {type(err).__name__}: {err}\n  hint: this is a bug in "
              "tbtc; please report it with the command line (TBTC_DEBUG=1 shows the "
              "traceback)", file=sys.stderr)
        return ExitStatus.INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
