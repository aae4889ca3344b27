"""The language server's re-check latency on specs of N lines (default 2,000): what an
editor waits for between a keystroke and its diagnostics.

For each way of writing a spec in benchmarks/lsp_specs.py (blocks of lets and trees, many
small trees, deep formulas, an imported library, indexed signals with quantifiers and a
period) it prints the time of :meth:`tbtc.lsp.analysis.Workspace.analyse` from scratch
(a document just opened: everything parsed and lowered) and after an edit inside a line
(a number of a statement in the middle changed) and after a new line in the middle (every
statement below moves): the best, the median and the worst wall time of N runs and the best
CPU time (the process's: on a shared machine the cost of the work itself), and the ratio
of the from-scratch time to the re-check's, both measured in this run.  The workspace is
the server's (the collector's full passes moved to idle time, see ``Workspace.collect``).
Then, for the first shape, what an editor asks next: the semantic tokens, and the index
of the statements that moved (built when first asked for); with --server, the time from
didChange to publishDiagnostics through ``tbtc lsp`` over stdio (needs pygls).

    .venv/bin/python benchmarks/lsp.py                 # 2,000 lines, every shape
    .venv/bin/python benchmarks/lsp.py --lines 500 --shapes blocks --server
"""
from __future__ import annotations

import argparse
import asyncio
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from lsp_specs import SHAPES  # noqa: E402
from tbtc.deep import call_deep  # noqa: E402
from tbtc.lsp.analysis import Workspace  # noqa: E402
from tbtc.lsp.features import semantic_tokens  # noqa: E402

BUDGET_MS = 100.0


def spec(lines: int) -> str:
    """The first shape's text (blocks of a comment, two lets and a tree)."""
    return SHAPES["blocks"](lines)[0]


def edits(text: str) -> tuple[str, str]:
    """The text after an edit inside a line (the last digit of a line in the middle that
    holds a digit), and after a new line in the middle."""
    middle = text.index("\n", len(text) // 2) + 1
    m = re.compile(r"\d(?=\D*$)", re.M).search(text, middle)
    assert m is not None
    digit = "8" if m.group() != "8" else "7"
    return (text[:m.start()] + digit + text[m.end():],
            text[:middle] + "# a new line\n" + text[middle:])


def _times(fn, repeat: int) -> tuple[float, float, float, float]:
    """The best, median and worst wall time and the best CPU time of ``fn``, in ms."""
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append((time.perf_counter() - t0) * 1000)
        cpu.append((time.process_time() - c0) * 1000)
    return min(wall), statistics.median(wall), max(wall), min(cpu)


def _row(name: str, t: tuple[float, float, float, float], extra: str = "") -> None:
    print(f"  {name:30s} {t[0]:8.1f} {t[1]:8.1f} {t[2]:8.1f} {t[3]:8.1f}{extra}")


def shape(name: str, lines: int, folder: Path, repeat: int, first: bool) -> None:
    text, libs = SHAPES[name](lines)
    for lib, lib_text in libs.items():
        (folder / lib).write_text(lib_text)
    path = folder / f"{name.replace(' ', '_')}.tbt"
    path.write_text(text)
    in_line, new_line = edits(text)
    print(f"{name}: {text.count(chr(10)):,} lines, {len(text):,} characters"
          + (f", importing {sum(t.count(chr(10)) for t in libs.values()):,} lines"
             if libs else ""))

    def scratch() -> None:
        ws = Workspace(freeze_gc=True)
        ws.open(path, text)
        ws.analyse(path)

    ws = Workspace(freeze_gc=True)
    ws.open(path, text)
    ws.analyse(path)
    problems = len(ws.analyses[path].problems)

    def recheck(versions: list[str], k=[0]) -> None:
        k[0] += 1
        ws.open(path, versions[k[0] % 2])
        ws.analyse(path)

    base = _times(scratch, repeat)
    _row("from scratch (open)", base, f"   {problems} problems")
    for what, after in (("re-check, edit in a line", in_line), ("re-check, new line", new_line)):
        t = _times(lambda: recheck([text, after]), repeat)
        lowered = ws._checkers[path].lowered
        _row(what, t, f"   scratch/this CPU {base[3] / t[3]:5.1f}x, worst {t[2] / BUDGET_MS:4.2f}"
                      f" x budget, {lowered} statements lowered")
    if first:
        a = ws.analyses[path]
        _row("semantic tokens (whole file)", _times(lambda: semantic_tokens(a), repeat))

        lazy = []
        for k in range(repeat):                  # after a new line, what a request builds
            recheck([text, new_line])
            t0, c0 = time.perf_counter(), time.process_time()
            ws.analyses[path].index.occurrences
            lazy.append(((time.perf_counter() - t0) * 1000, (time.process_time() - c0) * 1000))
        walls = sorted(w for w, _ in lazy)
        _row("index of the moved statements", (walls[0], statistics.median(walls), walls[-1],
                                               min(c for _, c in lazy)))


def phases(names: list[str], lines: int, repeat: int) -> None:
    print(f"  {'':30s} {'best':>8s} {'median':>8s} {'worst':>8s} {'CPU best':>8s}   (ms, "
          f"{repeat} runs; the budget of issue #18 is {BUDGET_MS:.0f} ms)")
    with tempfile.TemporaryDirectory() as folder:
        for k, name in enumerate(names):
            shape(name, lines, Path(folder).resolve(), repeat, k == 0)


def through_server(text: str, path: Path, repeat: int) -> None:
    from lsprotocol import types as T              # optional: the lsp extra
    from pygls.lsp.client import LanguageClient

    async def run() -> list[float]:
        client = LanguageClient("bench", "1")
        got: dict[int, float] = {}

        @client.feature(T.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
        def published(params: T.PublishDiagnosticsParams) -> None:
            got[params.version or 0] = time.perf_counter()

        await client.start_io(sys.executable, "-m", "tbtc", "lsp", cwd=str(path.parent))
        await client.initialize_async(T.InitializeParams(capabilities=T.ClientCapabilities()))
        client.initialized(T.InitializedParams())
        uri = path.as_uri()
        client.text_document_did_open(T.DidOpenTextDocumentParams(
            T.TextDocumentItem(uri, "tbt", 1, text)))
        while 1 not in got:
            await asyncio.sleep(0.001)
        at = text.index("y < 7\n")                 # the edit of the in-line re-check
        line = text.count("\n", 0, at)
        col = at - text.rfind("\n", 0, at) - 1 + 4
        waits = []
        for v in range(2, repeat + 2):
            sent = time.perf_counter()
            client.text_document_did_change(T.DidChangeTextDocumentParams(
                T.VersionedTextDocumentIdentifier(v, uri),
                [T.TextDocumentContentChangePartial(
                    T.Range(T.Position(line, col), T.Position(line, col + 1)), "87"[v % 2])]))
            while v not in got:
                await asyncio.sleep(0.0005)
            waits.append((got[v] - sent) * 1000)
        await client.shutdown_async(None)
        client.exit(None)
        await client.stop()
        return waits

    waits = asyncio.run(run())
    best, median = min(waits), statistics.median(waits)
    print(f"  {'didChange -> diagnostics':28s} {best:8.1f} ms {median:8.1f} ms "
          f"{'':11s}  wall = {best / BUDGET_MS:4.2f} x budget")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lines", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--shapes", default=",".join(SHAPES),
                    help=f"comma-separated, of: {', '.join(SHAPES)}")
    ap.add_argument("--server", action="store_true", help="also through `tbtc lsp` over stdio")
    args = ap.parse_args()
    names = [n.strip() for n in args.shapes.split(",") if n.strip()]
    call_deep(phases, names, args.lines, args.repeat)
    if args.server:
        text = spec(args.lines)
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder).resolve() / "big.tbt"
            path.write_text(text)
            through_server(text, path, args.repeat)


if __name__ == "__main__":
    main()
