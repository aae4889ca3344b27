"""Hostile inputs to every subcommand and to the Python API: each ends in tbtc's own
one-paragraph message and a non-zero exit, within seconds and under a memory cap.

Every command runs as a user runs it (``python -m tbtc`` in a subprocess) with its address
space capped (``RLIMIT_AS``) and a deadline: a hang, an exhausted memory, a traceback or an
"internal error" (a bug: exit 4) fails the case.  The deadline is generous for a loaded
machine; it catches hangs, it does not time anything.

Trust model of ``--signals``/``--inverse MODULE:FUNCTION``: the function is user code named
on the command line, imported as a Python import is (with the user's permissions), so
``os:system`` is accepted like any other function.  Nothing read from a spec, a trace, a
model file or a tbtc-ir document is ever imported, evaluated or executed: names and numbers
reach generated code only as literals (``repr``), and a tbtc-ir document is checked row by
row (:mod:`tbtc.codegen.json_check`).
"""
from __future__ import annotations

import copy
import importlib.util
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tbtc
from tbtc.errors import TbtError, UsageError
from tbtc.many_cli import load_callable

ROOT = Path(__file__).resolve().parents[1]
GRID = str(ROOT / "specs" / "gridworld.tbt")
DEMO = str(ROOT / "examples" / "traces" / "gridworld_obstacle.csv")
MAP = str(ROOT / "examples" / "maps" / "grid10.txt")
DEADLINE = 60            # seconds per command: a hang fails, a slow machine does not
MEMORY = 2 << 30         # bytes of address space per command

S = "signal x : real\n"
SPEC = S + "param eps = 0.5\ntbt main = F x > eps\n"
TRACE = "x\n1\n2\n3\n"
PERIOD = S + "period = 1 s\ntbt main = F[0 s, 1 s] x > 0\n"


def _cap(memory: int):
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    return limit


def tbtc_cli(tmp: Path, argv: list[str], files: dict | None = None, stdin: bytes = b"",
             memory: int = MEMORY, env: dict | None = None) -> tuple[int, str, str]:
    """Run ``python -m tbtc`` on ``argv`` in ``tmp`` (``@`` stands for ``tmp/``), after
    writing ``files`` there (a value may be a function of the path, e.g. ``os.mkfifo``)."""
    for name, data in (files or {}).items():
        path = tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if callable(data):
            data(str(path))
        else:
            path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    argv = [a.replace("@", f"{tmp}/") for a in argv]
    run_env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), *sys.path]), **(env or {}))
    done = subprocess.run([sys.executable, "-m", "tbtc", *argv], input=stdin, cwd=tmp,
                          capture_output=True, timeout=DEADLINE, preexec_fn=_cap(memory),
                          env=run_env)
    return done.returncode, done.stdout.decode(errors="replace"), \
        done.stderr.decode(errors="replace")


def assert_refused(rc: int, err: str, *fragments: str) -> None:
    """A documented non-zero status, tbtc's own message in one paragraph, no traceback."""
    assert rc in (1, 2, 3), (rc, err[-2000:])
    assert "Traceback" not in err and "internal error" not in err, err[-2000:]
    text = err.strip()
    assert text and "\n\n" not in text, err[-2000:]
    for f in fragments:
        assert f in text, text[-2000:]


def spec_case(spec: str | bytes, *fragments: str, trace: str = TRACE, extra=()):
    return (["eval", "@s.tbt", "@t.csv", *extra], {"s.tbt": spec, "t.csv": trace}, fragments)


def trace_case(trace, *fragments: str, name: str = "t.csv", spec: str = SPEC, command="eval"):
    return ([command, "@s.tbt", f"@{name}"], {"s.tbt": spec, name: trace}, fragments)


def _symlink_to(target: str):
    return lambda path: os.symlink(target, path)


def _sparse(size: int):
    def make(path: str) -> None:
        with open(path, "wb") as f:
            f.truncate(size)
    return make


CASES = {
    # --- specs: sizes, bounds and numbers
    "past-window-1e308": spec_case(S + "tbt main = x > 0 S[0, 1e308] x > 1\n"
                                   "tbt bad = F[0, 1e18] O[0, 1e18] x > 0",
                                   "spec too large", extra=["--tree", "bad"]),
    "past-window-under-seq": spec_case(S + "tbt main = seq(x > 0, F[0, 1e18] H[0, 1e18] x > 0)",
                                       "spec too large"),
    "past-under-a-huge-future-window-online": trace_case(
        TRACE, "spec too large", spec=S + "tbt main = F[0, 1e18] O[0, 3] x > 0",
        command="monitor"),
    "tiny-period-overflows-a-bound": spec_case(
        S + "period = 1e-300 s\ntbt main = timeout[1e10 s](x > 0)", "than a number can hold"),
    "period-zero": spec_case(S + "period = 0 s\ntbt main = F[0 s, 1 s] x > 0", "positive"),
    "literal-beyond-float64": spec_case(S + "tbt main = x > 1e999", "too large for a 64-bit"),
    "literal-400-digits": spec_case(S + "tbt main = x > " + "9" * 400, "too large for a 64-bit"),
    "reversed-interval": spec_case(S + "tbt main = F[5, 2] x > 0", "reversed"),
    "negative-bound": spec_case(S + "tbt main = G[-1, 2] x > 0", "at least 0"),
    "index-1e12": spec_case("signal hx[1000000000000] : real\ntbt main = hx[0] > 0",
                            "spec too large"),
    "quantifier-product": spec_case(
        S + "tbt main = all i in 0..999: all j in 0..999: all k in 0..999: x > i + j + k",
        "spec too large"),
    "tree-ladder": spec_case(S + "let t0 = x > 0\n" + "".join(
        f"let t{i + 1} = seq(t{i}, t{i})\n" for i in range(60)) + "tbt main = t60",
        "spec too large"),
    "fullwidth-digit": spec_case(S + "tbt main = F[0, \uff11] x > 0", "unexpected character"),
    "arabic-indic-digit": spec_case(S + "const c = \u0663\ntbt main = F x > c",
                                    "unexpected character"),
    "nul-byte": spec_case(S + "tbt main = x > 0\x00", "unexpected character"),
    "utf16-spec": spec_case((S + "tbt main = x > 0").encode("utf-16"), "not UTF-8"),
    # --- files the spec names or is
    "import-absolute": spec_case(S + 'import "/etc/passwd.tbt"\ntbt main = x > 0', "outside"),
    "import-dotdot": spec_case(S + 'import "../../../etc/x.tbt"\ntbt main = x > 0', "outside"),
    "import-self": spec_case(S + 'import "s.tbt"\ntbt main = x > 0', "import cycle"),
    "import-devzero": spec_case(S + 'import "/dev/zero"\ntbt main = x > 0', ".tbt files"),
    "import-fifo": (["check", "@s.tbt"], {"f.tbt": os.mkfifo, "s.tbt": 'import "f.tbt"\n' + SPEC},
                    ("FIFO",)),
    "import-symlink-out": (["check", "@s.tbt"], {"l.tbt": _symlink_to("/etc/passwd"),
                                                 "s.tbt": 'import "l.tbt"\n' + SPEC},
                           ("outside",)),
    "spec-is-devzero": (["eval", "/dev/zero", "@t.csv"], {"t.csv": TRACE}, ("device",)),
    "spec-is-a-folder": (["fmt", "@d"], {"d/x": ""}, ("folder",)),
    "spec-is-huge": (["check", "@s.tbt"], {"s.tbt": _sparse(300 << 20)}, ("MiB",)),
    # --- traces
    "trace-nan": trace_case("x\n1\nnan\n", "not allowed"),
    "trace-garbage": trace_case(bytes(range(256)) * 20, "UTF-8"),
    "trace-mismatched-row": trace_case("x,y\n1\n", "cells"),
    "trace-header-only": trace_case("x\n", "no samples"),
    "trace-huge-field": trace_case("x\n" + "1" * (3 << 20) + "\n", "field"),
    "trace-300000-columns": trace_case(",".join(f"c{i}" for i in range(300_000)) + ",x\n" +
                                       "1," * 300_000 + "1\n", "no column", spec=S +
                                       "signal y : real\ntbt main = F x > y"),
    "trace-too-many-rows": trace_case("x\n" + "1\n" * 10_000_001, "rows"),
    "trace-bad-last-of-1e7-rows": trace_case("x\n" + "1\n" * 9_999_998 + "abc\n",
                                             "row 10000000", "(sample 9999998)"),
    "trace-sparse-300MiB": trace_case(_sparse(300 << 20), "", name="z.csv"),
    "trace-json-deep": trace_case("[" * 100_000, "nested too deeply", name="t.json"),
    "trace-json-many-values": trace_case("[" + "1," * 12_000_000 + "1]", "values",
                                         name="t.json"),
    "trace-devzero": trace_case(_symlink_to("/dev/zero"), "device", name="z.csv"),
    "trace-fifo": trace_case(os.mkfifo, "FIFO", name="f.csv"),
    "trace-t-nan": trace_case("t,x\n0,1\nnan,1\n2,1\n", "period", spec=PERIOD),
    "trace-t-decreasing": trace_case("t,x\n0,1\n2,1\n1,1\n", "period", spec=PERIOD),
    # --- monitor streams
    "monitor-garbage": trace_case(bytes(range(128, 256)) * 20, "UTF-8", command="monitor"),
    "monitor-jsonl-deep": trace_case("[" * 100_000 + "\n", "nested too deeply", name="t.jsonl",
                                     command="monitor"),
    "monitor-jsonl-broken": trace_case('{"x": 1\n', "not valid JSON", name="t.jsonl",
                                       command="monitor"),
    "monitor-t-decreasing": trace_case("t,x\n0,1\n2,1\n1,1\n", "period", spec=PERIOD,
                                       command="monitor"),
    "monitor-devzero": (["monitor", "@s.tbt", "/dev/zero"], {"s.tbt": SPEC}, ("longer",)),
    # --- options
    "D-garbage": (["eval", "@s.tbt", "@t.csv", "-D", "garbage"], {"s.tbt": SPEC, "t.csv": TRACE},
                  ("name=value",)),
    "D-nan": (["eval", "@s.tbt", "@t.csv", "-D", "eps=nan"], {"s.tbt": SPEC, "t.csv": TRACE},
              ("finite",)),
    "D-period-1e-320": (["eval", "@s.tbt", "@t.csv", "-D", "period=1e-320"],
                        {"s.tbt": PERIOD, "t.csv": TRACE}, ()),
    "D-past-bound-1e300": (["eval", "@s.tbt", "@t.csv", "-D", "K=1e300"], {
        "s.tbt": S + "param K = 2\ntbt main = F[0, K] O[0, K] x > 0", "t.csv": TRACE},
        ("spec too large",)),
    "jobs-zero": (["repair", GRID, "@d", "--model", f"grid:{MAP}", "--out", "@o", "--jobs", "0"],
                  {"d/a.csv": TRACE}, ()),
    "time-limit-nan": (["repair", GRID, DEMO, "--model", f"grid:{MAP}", "--out", "@o.csv",
                        "--time-limit", "nan"], {}, ()),
    "length-1e12": (["compile", GRID, "--target", "mps", "-o", "@o.mps", "--length",
                     "1000000000000", "--model", "integrator:v=1,dt=1"], {}, ("spec too large",)),
    "plot-to-dev-full": (["eval", "@s.tbt", "@t.csv", "--plot", "/dev/full"],
                         {"s.tbt": SPEC, "t.csv": TRACE}, ("No space left",)),
    "compile-to-dev-full": (["compile", "@s.tbt", "--target", "json", "-o", "/dev/full"],
                            {"s.tbt": SPEC}, ("No space left",)),
    # --- model files
    "grid-ragged": (["repair", GRID, DEMO, "--model", "grid:@m.txt", "--out", "@o.csv"],
                    {"m.txt": "0 0 0\n0 0\n"}, ("row has 2 cells",)),
    "grid-devzero": (["repair", GRID, DEMO, "--model", "grid:/dev/zero", "--out", "@o.csv"], {},
                     ("regular file",)),
    "lti-wrong-shape": (["repair", GRID, DEMO, "--model", "lti:@m.json", "--out", "@o.csv"], {
        "m.json": json.dumps({"signals": ["x", "y"], "A": [[1, 0]], "B": [[1], [0]],
                              "u_min": [-1], "u_max": [1]})}, ("expected 2×2",)),
    "lti-nan": (["repair", GRID, DEMO, "--model", "lti:@m.json", "--out", "@o.csv"], {
        "m.json": '{"signals": ["x", "y"], "A": [[NaN, 0], [0, 1]], "B": [[1], [0]], '
                  '"u_min": [-1], "u_max": [1]}'}, ("NaN",)),
    "lti-200000-inputs": (["repair", GRID, DEMO, "--model", "lti:@m.json", "--out", "@o.csv"], {
        "m.json": json.dumps({"signals": ["x", "y"], "A": [[1, 0], [0, 1]],
                              "B": [[0.5] * 200_000, [0] * 200_000], "u_min": [-1] * 200_000,
                              "u_max": [1] * 200_000})}, ("inputs",)),
    "signals-for-a-folder": (["eval", "@s.tbt", "@d", "--signals", "nosuchmodule:f"],
                             {"s.tbt": SPEC, "d/a.csv": TRACE}, ("--signals maps",)),
    "inverse-for-a-file": (["repair", GRID, DEMO, "--model", f"grid:{MAP}", "--out", "@o.csv",
                            "--inverse", "os:system"], {}, ("--inverse maps",)),
    "dubins-nan": (["repair", GRID, DEMO, "--model", "dubins:v=1,w=nan,dt=1", "--out", "@o.csv"],
                   {}, ("dubins",)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_hostile_command_ends_in_one_paragraph(name: str, tmp_path: Path) -> None:
    argv, files, fragments = CASES[name]
    rc, _, err = tbtc_cli(tmp_path, argv, files)
    assert_refused(rc, err, *fragments)


@pytest.mark.parametrize("spec", [SPEC, S + "tbt main = F " + "not " * 150_000 + "x > 0"])
def test_an_address_space_below_the_deep_threads_stack_is_not_a_crash(spec: str,
                                                                      tmp_path: Path) -> None:
    """Under ``ulimit -v`` of 800 MiB the deep thread's 1 GiB stack cannot be reserved: a
    smaller one is, with a recursion limit it holds (a spec nested deeper than that limit
    is "spec too large", not a crash)."""
    rc, out, err = tbtc_cli(tmp_path, ["eval", "@s.tbt", "@t.csv"], {"s.tbt": spec,
                                                                    "t.csv": TRACE},
                            memory=800 << 20)
    if rc:
        assert_refused(rc, err, "spec too large")
    else:
        assert "robustness" in out, err[-2000:]


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed")
@pytest.mark.parametrize("address, fragment", [("127.0.0.1:1", "cannot reach"),
                                               ("::::garbage", "HOST:PORT"),
                                               ("localhost:99999", "HOST:PORT")])
def test_a_dead_ray_address_fails_fast(address: str, fragment: str, tmp_path: Path) -> None:
    rc, _, err = tbtc_cli(tmp_path, ["eval", "@s.tbt", "@d", "--engine", "ray", "--address",
                                     address], {"s.tbt": SPEC, "d/a.csv": TRACE}, memory=8 << 30)
    assert_refused(rc, err, fragment)


@pytest.mark.skipif(importlib.util.find_spec("minari") is None, reason="minari is not installed")
@pytest.mark.parametrize("ref", ["minari:../../etc", "minari:/etc/passwd", "minari:"])
def test_a_minari_id_reads_only_local_datasets(ref: str, tmp_path: Path) -> None:
    rc, _, err = tbtc_cli(tmp_path, ["eval", "@s.tbt", ref], {"s.tbt": SPEC},
                          env={"MINARI_DATASETS_PATH": str(tmp_path / "datasets")})
    assert_refused(rc, err, "no local Minari dataset")


# ------------------------------------------------------------------ the language server
def _frame(obj: dict) -> bytes:
    body = json.dumps(obj).encode()
    return b"Content-Length: %d\r\n\r\n" % len(body) + body


@pytest.mark.skipif(importlib.util.find_spec("pygls") is None, reason="needs the lsp extra")
def test_bad_documents_do_not_kill_the_language_server(tmp_path: Path) -> None:
    uri = (tmp_path / "x.tbt").as_uri()
    texts = [S + "tbt main = " + "(" * 100_000, "\x00\ufeff" * 1000,
             SPEC + "tbt q = F[0, 1e308] O[0, 1e308] x > 0\n", S + "tbt main = x > 1e999",
             "signal hx[1000000000000] : real\ntbt main = all i in 0..999999999: hx[i] > 0"]
    msgs = [_frame({"jsonrpc": "2.0", "id": 1, "method": "initialize",
                    "params": {"capabilities": {}}}),
            _frame({"jsonrpc": "2.0", "method": "initialized", "params": {}})]
    for v, text in enumerate(texts, 1):
        msgs.append(_frame({"jsonrpc": "2.0", "method": "textDocument/didOpen" if v == 1 else
                            "textDocument/didChange", "params": {
                                "textDocument": {"uri": uri, "languageId": "tbt", "version": v,
                                                 "text": text} if v == 1 else
                                {"uri": uri, "version": v}, **({} if v == 1 else {
                                    "contentChanges": [{"text": text}]})}}))
    msgs += [_frame({"jsonrpc": "2.0", "id": 9, "method": "shutdown"}),
             _frame({"jsonrpc": "2.0", "method": "exit"})]
    rc, out, err = tbtc_cli(tmp_path, ["lsp"], stdin=b"".join(msgs))
    assert rc == 0, err[-2000:]
    assert '"id": 9' in out.replace('"id":9', '"id": 9'), out[-2000:]
    assert "Traceback" not in err, err[-2000:]


LSP_START = [_frame({"jsonrpc": "2.0", "id": 1, "method": "initialize",
                     "params": {"capabilities": {}}}),
             _frame({"jsonrpc": "2.0", "method": "initialized", "params": {}})]
LSP_END = [_frame({"jsonrpc": "2.0", "id": 9, "method": "shutdown"}),
           _frame({"jsonrpc": "2.0", "method": "exit"})]


def _answered(out: str, msg_id: int) -> bool:
    return f'"id": {msg_id}' in out.replace(f'"id":{msg_id}', f'"id": {msg_id}')


@pytest.mark.skipif(importlib.util.find_spec("pygls") is None, reason="needs the lsp extra")
def test_a_frame_claiming_1e11_bytes_is_not_read_into_memory(tmp_path: Path) -> None:
    """The claimed body is what follows the header, so the requests after it are part of it:
    the input ends inside it, and the server stops with its message (it never allocates
    10¹¹ bytes, under a 2 GiB cap)."""
    hostile = b"Content-Length: 100000000000\r\n\r\n"
    rc, out, err = tbtc_cli(tmp_path, ["lsp"], stdin=b"".join([*LSP_START, hostile, *LSP_END]))
    assert_refused(rc, err, "100,000,000,000 bytes", "at most 64 MiB", "the input ended")
    assert _answered(out, 1), out[-2000:]


@pytest.mark.skipif(importlib.util.find_spec("pygls") is None, reason="needs the lsp extra")
def test_a_message_over_the_limit_is_dropped_and_the_server_keeps_serving(tmp_path: Path
                                                                         ) -> None:
    from tbtc.lsp.frames import MAX_MESSAGE
    size = MAX_MESSAGE + 1
    big = b"Content-Length: %d\r\n\r\n" % size + b" " * size
    rc, out, err = tbtc_cli(tmp_path, ["lsp"], stdin=b"".join([*LSP_START, big, *LSP_END]))
    assert rc == 0 and "Traceback" not in err, err[-2000:]
    assert f"message of {size:,} bytes" in out and "window/showMessage" in out, out[-2000:]
    assert _answered(out, 9), out[-2000:]


@pytest.mark.skipif(importlib.util.find_spec("pygls") is None, reason="needs the lsp extra")
@pytest.mark.parametrize("stdin, fragment", [
    (b"\x00" * (1 << 17), "not the Language Server Protocol"),        # /dev/zero
    (b"Content-Length: 100\r\n\r\n{\"a\":", "ended 5 bytes into a message of 100"),
])
def test_an_input_that_is_not_lsp_stops_the_server_with_one_message(
        stdin: bytes, fragment: str, tmp_path: Path) -> None:
    rc, _, err = tbtc_cli(tmp_path, ["lsp"], stdin=stdin)
    assert_refused(rc, err, fragment)


# ------------------------------------------------------------------ the Python API
IR = {"format": "tbtc-ir", "version": 2, "file": "<s>", "params": [],
      "signals": [{"name": "x", "type": "real", "lo": 0.0, "hi": 10.0}],
      "nodes": [{"node": "Num", "fields": {"value": 5.0}, "children": []},
                {"node": "Var", "fields": {"name": "x"}, "children": []},
                {"node": "Compare", "fields": {"op": ">"}, "children": [1, 0]},
                {"node": "Eventually", "fields": {"lo": 0, "hi": None}, "children": [2]},
                {"node": "Leaf", "fields": {}, "children": [3], "label": None}],
      "trees": [{"name": "main", "root": 4}]}
EVIL = "__import__('os').system('touch PWNED')"


def _doc(edit) -> str:
    doc = copy.deepcopy(IR)
    edit(doc)
    return json.dumps(doc)


BAD_IR = {
    "string-bound": lambda d: d["signals"][0].update(lo=EVIL),
    "string-number": lambda d: d["nodes"][0]["fields"].update(value=EVIL),
    "unknown-operator": lambda d: d["nodes"][2]["fields"].update(op="__import__"),
    "string-interval": lambda d: d["nodes"][3]["fields"].update(hi="9"),
    "negative-interval": lambda d: d["nodes"][3]["fields"].update(hi=-5),
    "reversed-interval": lambda d: d["nodes"][3]["fields"].update(lo=5, hi=2),
    "expression-as-formula": lambda d: d["nodes"][3].update(children=[0]),
    "formula-as-root": lambda d: d["trees"][0].update(root=3),
    "root-out-of-range": lambda d: d["trees"][0].update(root=10 ** 9),
    "unknown-type": lambda d: d["signals"][0].update(type="complex"),
    "no-nodes": lambda d: d.pop("nodes"),
    "nodes-not-a-list": lambda d: d.update(nodes={}),
    "unknown-field": lambda d: d["nodes"][3]["fields"].update(evil=1),
    "duplicate-signal": lambda d: d["signals"].append(dict(d["signals"][0])),
    "cycle": lambda d: d["nodes"][2].update(children=[2, 0]),
    "too-many-children": lambda d: d["nodes"][3].update(children=[2, 2]),
}


@pytest.mark.parametrize("name", sorted(BAD_IR))
def test_a_hostile_tbtc_ir_document_is_one_error(name: str) -> None:
    with pytest.raises(UsageError) as info:
        tbtc.loads_json(_doc(BAD_IR[name]))
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("text", ["[" * 100_000, "\x00\xff", "", "null", "[]"])
def test_a_tbtc_ir_document_that_is_not_json_is_one_error(text: str) -> None:
    with pytest.raises(UsageError):
        tbtc.loads_json(text)


def test_names_of_a_tbtc_ir_document_reach_generated_code_as_literals(tmp_path: Path,
                                                                      monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    evil = f"x'] or {EVIL} or sample['"

    def rename(d):
        d["signals"][0]["name"] = evil
        d["nodes"][1]["fields"]["name"] = evil
    spec = tbtc.loads_json(_doc(rename))
    assert spec.robustness({evil: np.array([1.0, 7.0])}) == 2.0
    spec.monitor().update({evil: 1.0})
    exec(tbtc.codegen.generate_python(spec), {})       # noqa: S102 - the test's point
    assert not (tmp_path / "PWNED").exists()


def test_the_ir_of_every_example_spec_round_trips() -> None:
    for path in sorted((ROOT / "specs").glob("*.tbt")):
        spec = tbtc.load(path)
        assert tbtc.loads_json(tbtc.codegen.generate_json(spec)) == spec, path


@pytest.mark.parametrize("text, fragment", [
    (S + "tbt main = x > 0 S[0, 1e308] x > 1", None),        # clamped exactly: a value
    (S + "tbt main = O[1000000000000000000, 1000000000000000001] x > 0", None),
    (S + "tbt main = F[0, 1e18] O[0, 1e18] x > 0", "spec too large"),
])
def test_huge_past_windows_in_the_api(text: str, fragment: str | None) -> None:
    spec = tbtc.loads(text)
    if fragment is None:
        assert spec.robustness({"x": np.array([1.0, 2.0])}) in (0.0, -np.inf)
    else:
        with pytest.raises(TbtError, match=fragment):
            spec.robustness({"x": np.array([1.0, 2.0])})


@pytest.mark.parametrize("module, fragment", [
    ("def (", "SyntaxError"), ("raise RuntimeError('boom')", "RuntimeError: boom")])
def test_a_signal_map_module_that_fails_to_import_is_a_usage_error(
        module: str, fragment: str, tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "hostile_map.py").write_text(module)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(UsageError, match=fragment):
        load_callable("hostile_map:f", "--signals")
    sys.modules.pop("hostile_map", None)


@pytest.mark.parametrize("column", [np.ones(3), np.ones((4, 2)), np.array(["a"] * 4)])
def test_a_batch_sample_of_the_wrong_shape_is_a_trace_error(column) -> None:
    from tbtc.errors import TraceError
    from tbtc.online import BatchMonitor
    spec = tbtc.loads("signal x : real in [0, 10]\nsignal b : bool\ntbt main = F x > 5")
    monitor = BatchMonitor(spec, "main", 4)
    with pytest.raises(TraceError):
        monitor.update({"x": column, "b": np.ones(4)})
    assert monitor.update({"x": np.full(4, 6.0), "b": np.ones(4)}).tolist() == [1.0] * 4


@pytest.mark.parametrize("text", [b"signal x : real\ntbt main = x > 0", None, 5])
def test_loads_of_what_is_not_text_is_a_clear_type_error(text) -> None:
    with pytest.raises(TypeError, match="tbtc.loads takes"):
        tbtc.loads(text)
