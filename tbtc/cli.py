"""The ``tbtc`` command.  Each subcommand parses its arguments, makes one library call
and prints; every :class:`TbtError` becomes a message and an exit status:
0 ok, 1 errors in specs or traces, 2 usage (bad options, missing files).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Callable, Sequence

from tbtc import __version__  # noqa: F401
from tbtc.errors import TbtError, UsageError
from tbtc.syntax.diagnostics import render_error

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own errors: usage line, message, exit 2
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _report(err: TbtError) -> int:
    print(render_error(err, getattr(err, "sources", {})), file=sys.stderr)
    return 2 if isinstance(err, UsageError) else 1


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
    from tbtc.check import check_file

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
def _atomic_write(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        if path.exists():
            os.chmod(tmp, path.stat().st_mode & 0o7777)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def cmd_fmt(args) -> int:
    from tbtc.check import read_spec
    from tbtc.syntax.parser import parse
    from tbtc.syntax.printer import format_module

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
                _atomic_write(path, out)
                print(f"{f}: reformatted")
        else:
            sys.stdout.write(out)
    return status


# ------------------------------------------------------------------ eval
def _num(v: float):
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return float(v)


def cmd_eval(args) -> int:
    from tbtc.api import as_trace, load
    from tbtc.eval.offline import evaluate

    if args.alternatives < 0:
        raise UsageError("--alternatives must be a whole number >= 0")
    spec = load(args.spec, _params(args.define), _include(args))
    tree_name = args.tree or spec.default_tree_name()
    tree = spec.tree(tree_name)
    trace = as_trace(spec, args.trace, allow_out_of_bounds=args.allow_out_of_bounds)
    want_segments = args.segments or args.json or args.plot is not None
    res = evaluate(tree, trace, trace.length, segments=want_segments,
                   alternatives=args.alternatives)
    if args.plot is not None:
        from tbtc.plot import plot_segments

        plot_segments(spec, trace, res, args.plot, title=f"{Path(args.spec).name}: {tree_name}")
    if args.json:
        obj = {"tree": tree_name, "length": trace.length, "robustness": _num(res.robustness),
               "satisfied": bool(res.robustness > 0),
               "segments": [_segment_json(s) for s in res.segments]}
        if args.alternatives:
            obj["alternatives"] = [[_segment_json(s) for s in alt] for alt in res.alternatives]
        print(json.dumps(obj, allow_nan=False))   # NaN is not JSON; the NaN rule keeps it out
        return 0
    verdict = "satisfied" if res.robustness > 0 else "violated"
    print(f"{tree_name}: robustness {_shown(res.robustness)} ({verdict}) on {trace.length} "
          f"samples")
    if args.segments:
        _print_segments(res.segments)
    for k, alt in enumerate(res.alternatives, 1):
        print(f"\nalternative {k}:")
        _print_segments(alt)
    if args.plot is not None:
        print(f"plot written to {args.plot}")
    return 0


def _segment_json(s) -> dict:
    return {"node": s.node, "lower": int(s.lower), "upper": int(s.upper),
            "robustness": _num(s.robustness)}


def _shown(v: float) -> str:
    return "inf" if v == math.inf else "-inf" if v == -math.inf else f"{v:.6g}"


def _print_segments(segments) -> None:
    rows = [(s.node, f"[{s.lower}, {s.upper}]", _shown(s.robustness)) for s in segments]
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in
              enumerate(("node", "segment", "robustness"))]
    print(f"{'node':<{widths[0]}}  {'segment':<{widths[1]}}  {'robustness':>{widths[2]}}")
    for r in rows:
        print(f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:>{widths[2]}}")


# ------------------------------------------------------------------ monitor
def cmd_monitor(args) -> int:
    from tbtc.api import load
    from tbtc.online import make_monitor
    from tbtc.stream import read_rows

    spec = load(args.spec, _params(args.define), _include(args))
    mon = make_monitor(spec, args.tree, allow_out_of_bounds=args.allow_out_of_bounds)
    source = "<stdin>" if args.trace in (None, "-") else args.trace
    fmt = args.format or ("jsonl" if source.endswith((".jsonl", ".ndjson")) else "csv")
    try:
        stream = sys.stdin if source == "<stdin>" else open(source, encoding="utf-8", newline="")
    except OSError as err:
        raise UsageError(f"{source}: cannot read it ({err.strerror})") from None
    with stream:
        for k, (row, sample) in enumerate(read_rows(stream, fmt, spec.signals, source,
                                                     args.allow_out_of_bounds)):
            value = mon.update(sample)
            if args.verdict:
                lo, hi = mon.interval()
                line = f"{k},{_shown(value)},{mon.verdict},{_shown(lo)},{_shown(hi)}"
            else:
                line = f"{k},{_shown(value)}"
            print(line, flush=True)
    return 0


# ------------------------------------------------------------------ repair
def cmd_repair(args) -> int:
    from tbtc.repair_cli import run_repair

    if args.time_limit is not None and args.time_limit <= 0:
        raise UsageError("--time-limit must be a positive number of seconds")
    return run_repair(args, _params(args.define))


# ------------------------------------------------------------------ compile
def cmd_compile(args) -> int:
    from tbtc.api import load

    spec = load(args.spec, _params(args.define), _include(args))
    target = args.target
    if target in ("python", "gym", "json"):
        from tbtc.codegen import generate_gym, generate_json, generate_python

        text = {"python": lambda: generate_python(spec, args.tree),
                "gym": lambda: generate_gym(spec, args.tree),
                "json": lambda: generate_json(spec)}[target]()
        if args.output in (None, "-"):
            sys.stdout.write(text)
        else:
            out = Path(args.output)
            if not out.parent.exists():
                raise UsageError(f"cannot write {out}: folder {out.parent} does not exist")
            _atomic_write(out, text)
            print(f"wrote {out} ({target})", file=sys.stderr)
        return 0
    return _compile_milp(spec, args)


def _compile_milp(spec, args) -> int:
    try:
        from tbtc.milp.compile import compile_model
    except ImportError:
        raise UsageError(f"--target {args.target} is not available in this version") from None
    if args.output in (None, "-"):
        raise UsageError(f"--target {args.target} needs -o FILE")
    if args.length is None or args.model is None:
        raise UsageError(f"--target {args.target} needs --length N and --model MODEL",
                         None, "e.g. --length 50 --model grid:examples/maps/grid10.txt")
    compile_model(spec, args.tree, args.model, args.length, args.output, args.target)
    print(f"wrote {args.output} ({args.target})", file=sys.stderr)
    return 0


# ------------------------------------------------------------------ main
def _build() -> argparse.ArgumentParser:
    p = _Parser(prog="tbtc", description="Temporal Behavior Trees: check specs, score and monitor traces, repair demonstrations, generate code.")
    p.add_argument("--version", action="version", version=f"tbtc {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    c = sub.add_parser("check", help="check .tbt files; errors as FILE:LINE:COL")
    c.add_argument("files", nargs="+", metavar="FILE")
    _search_path(c)
    c.set_defaults(func=cmd_check)

    f = sub.add_parser("fmt", help="print .tbt files in canonical form")
    f.add_argument("files", nargs="+", metavar="FILE")
    g = f.add_mutually_exclusive_group()
    g.add_argument("--check", action="store_true", help="exit 1 if a file is not formatted")
    g.add_argument("--write", action="store_true", help="rewrite files in place (atomically)")
    f.set_defaults(func=cmd_fmt)

    e = sub.add_parser("eval", help="robustness of a trace (CSV, NPZ, JSON, JSON lines)")
    e.add_argument("spec", metavar="SPEC")
    e.add_argument("trace", metavar="TRACE")
    e.add_argument("--tree", metavar="NAME", help="which tbt to evaluate (default: main)")
    e.add_argument("-D", dest="define", action="append", metavar="NAME=VALUE",
                   help="override a param")
    e.add_argument("--json", action="store_true", help="one JSON object on stdout")
    e.add_argument("--segments", action="store_true", help="print the witness segmentation")
    e.add_argument("--alternatives", type=int, default=0, metavar="K",
                   help="also the K next-best segmentations")
    e.add_argument("--allow-out-of-bounds", action="store_true",
                   help="accept values outside the declared signal bounds")
    e.add_argument("--plot", metavar="PNG", help="plot the signals with the leaf segments")
    _search_path(e)
    e.set_defaults(func=cmd_eval)

    m = sub.add_parser("monitor", help="robustness of the prefix after every row of a live trace")
    m.add_argument("spec", metavar="SPEC")
    m.add_argument("trace", metavar="TRACE", nargs="?", default="-",
                   help="CSV or JSON lines file, or - for standard input (default)")
    m.add_argument("--tree", metavar="NAME", help="which tbt to monitor (default: main)")
    m.add_argument("-D", dest="define", action="append", metavar="NAME=VALUE",
                   help="override a param")
    m.add_argument("--format", choices=("csv", "jsonl"),
                   help="input format (default: from the suffix, else csv)")
    m.add_argument("--verdict", action="store_true",
                   help="also print the verdict and the interval of possible final values")
    m.add_argument("--allow-out-of-bounds", action="store_true",
                   help="accept values outside the declared signal bounds")
    _search_path(m)
    m.set_defaults(func=cmd_monitor)

    r = sub.add_parser("repair", help="the closest trace that satisfies the spec (MILP/LP)")
    r.add_argument("spec", metavar="SPEC")
    r.add_argument("trace", metavar="TRACE|DIR", help="a trace file, or a folder of them")
    r.add_argument("--model", required=True, metavar="MODEL",
                   help="grid:MAP[,stay=false] | integrator:v=..,dt=.. | dubins:v=..,w=..,dt=.. "
                        "| lti:FILE")
    r.add_argument("--out", required=True, metavar="OUT", help="output file, or folder for DIR")
    r.add_argument("--tree", metavar="NAME", help="which tbt (default: main)")
    r.add_argument("-D", dest="define", action="append", metavar="NAME=VALUE",
                   help="override a param")
    r.add_argument("--method", choices=("milp", "landmark"), default="milp")
    r.add_argument("--metric", choices=("l1", "linf", "l2"), default="l1")
    r.add_argument("--solver", choices=("highs", "gurobi"), default="highs")
    r.add_argument("--time-limit", type=float, metavar="S", help="seconds per trace")
    r.add_argument("--margin", type=float, help="required robustness (default: small, > 0)")
    r.add_argument("--free-start", action="store_true", help="let the first sample move too")
    r.add_argument("--jobs", type=int, default=0, metavar="N",
                   help="worker processes for a folder (default: one per CPU)")
    r.add_argument("--allow-out-of-bounds", action="store_true",
                   help="accept input values outside the declared signal bounds")
    _search_path(r)
    r.set_defaults(func=cmd_repair)

    c = sub.add_parser("compile", help="generate code (python, gym, json) or a MILP (mps, lp)")
    c.add_argument("spec", metavar="SPEC")
    c.add_argument("--target", required=True, choices=("python", "gym", "json", "mps", "lp"))
    c.add_argument("-o", "--output", metavar="FILE", help="output file (default: stdout)")
    c.add_argument("--tree", metavar="NAME", help="which tbt (default: main)")
    c.add_argument("-D", dest="define", action="append", metavar="NAME=VALUE",
                   help="override a param")
    c.add_argument("--length", type=int, metavar="N", help="trace length (mps, lp)")
    c.add_argument("--model", metavar="MODEL", help="dynamics model (mps, lp), as for repair")
    _search_path(c)
    c.set_defaults(func=cmd_compile)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = _build()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return 2
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except TbtError as err:
        return _report(err)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0
    except MemoryError:
        print("tbtc: out of memory; try a shorter trace", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
