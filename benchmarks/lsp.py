"""The language server's re-check latency on a generated spec of N lines (default 2,000):
what an editor waits for between a keystroke and its diagnostics.

It prints the best and the median wall time and the best CPU time of each phase of
:meth:`tbtc.lsp.analysis.Workspace.analyse` (parse, index, check), of the whole re-check
after an edit inside a line (one statement is parsed again) and after a new line in the
middle (every statement below moves, so it is parsed again), of the semantic tokens, and
the ratio of the re-check to the 100 ms budget of issue #18;
with --server, also the time from didChange to publishDiagnostics through ``tbtc lsp``
over stdio (needs pygls).

    .venv/bin/python benchmarks/lsp.py                 # 2,000 lines
    .venv/bin/python benchmarks/lsp.py --lines 500 --server
"""
from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tbtc.check import check_module  # noqa: E402
from tbtc.deep import call_deep  # noqa: E402
from tbtc.lsp.analysis import Workspace  # noqa: E402
from tbtc.lsp.features import semantic_tokens  # noqa: E402
from tbtc.lsp.incremental import IncrementalParser  # noqa: E402
from tbtc.lsp.index import Source, index_module  # noqa: E402
from tbtc.syntax.parser import parse  # noqa: E402

BUDGET_MS = 100.0


def spec(lines: int) -> str:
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
    return "\n".join(out) + "\n"


def _times_ms(fn, repeat: int) -> tuple[float, float, float]:
    """The best and the median wall time and the best CPU time (the process's, the deep
    thread's included): on a shared machine the CPU time is the cost of the work itself,
    the median wall time what an editor sees there."""
    times, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append((time.perf_counter() - t0) * 1000)
        cpu.append((time.process_time() - c0) * 1000)
    return min(times), statistics.median(times), min(cpu)


def phases(text: str, path: Path, repeat: int) -> None:
    ws = Workspace()
    middle = text.index("\n", len(text) // 2) + 1
    same_lines = [text, text.replace("y < 7\n", "y < 8\n", 1)]     # one statement changes
    new_line = [text, text[:middle] + "# a new line\n" + text[middle:]]  # the rest moves

    def recheck(versions: list[str], k=[0]) -> None:
        k[0] += 1
        ws.open(path, versions[k[0] % 2])
        ws.analyse(path)

    module = parse(text, str(path))
    inc = IncrementalParser()
    rows = [
        ("parse (whole text)", lambda: call_deep(parse, text, str(path))),
        ("parse (incremental)", lambda k=[0]: inc.parse(same_lines[k.append(0) or len(k) % 2],
                                                       str(path))),
        ("index (whole)", lambda: index_module(module, Source(text), path)),
        ("check (elaborate)", lambda: check_module(module, None, path.parent, {}, path)),
        ("re-check, edit in a line", lambda: recheck(same_lines)),
        ("re-check, new line", lambda: recheck(new_line)),
        ("semantic tokens", lambda: semantic_tokens(ws.analyses[path])),
    ]
    recheck(same_lines)
    print(f"  {'':28s} {'wall best':>11s} {'median':>11s} {'CPU best':>11s}")
    for name, fn in rows:
        best, median, cpu = _times_ms(fn, repeat)
        ratio = f"  CPU = {cpu / BUDGET_MS:4.2f} x budget" if name.startswith("re-") else ""
        print(f"  {name:28s} {best:8.1f} ms {median:8.1f} ms {cpu:8.1f} ms{ratio}")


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
    ap.add_argument("--server", action="store_true", help="also through `tbtc lsp` over stdio")
    args = ap.parse_args()
    text = spec(args.lines)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder).resolve() / "big.tbt"
        path.write_text(text)
        print(f"re-check of a {text.count(chr(10)):,}-line spec "
              f"({len(text):,} characters), {args.repeat} runs:")
        phases(text, path, args.repeat)
        if args.server:
            through_server(text, path, args.repeat)


if __name__ == "__main__":
    main()
