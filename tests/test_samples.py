"""One validator for samples (issue 11 §4b): every reader gives the same verdict and message.

The rule table below is read by every path that takes samples: trace files (CSV, JSON),
in-memory traces, ``tbtc monitor``'s stream, Monitor, BatchMonitor, the reward
wrappers' sample check and the module ``tbtc compile --target python`` generates.
"""
from __future__ import annotations

import io
import json
import math
import re
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
from budget import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import tbtc
from tbtc.codegen import generate_python
from tbtc.errors import TraceError
from tbtc.online.sample import compile_reader
from tbtc.sample_rules import SampleError, column_values, one_value
from tbtc.samples import SampleReader, rules
from tbtc.stream import read_rows
from tbtc.trace import load_trace, validate

SPEC = tbtc.loads("signal r : real in [0, 10]\nsignal n : int in [0, 9]\nsignal b : bool\n"
                  "tbt main = G (r >= 0 and n >= 0 and b)")
GOOD: dict[str, Any] = {"r": 1.0, "n": 1, "b": 1}
BOUNDS = "pass allow_out_of_bounds=True"

# (signal, value, the float it reads as, or a fragment of the one message)
TABLE: list[tuple[str, Any, float | str]] = [
    ("r", 1.5, 1.5), ("r", "2.5", 2.5), ("r", " 3 ", 3.0), ("r", 7, 7.0),
    ("r", 11.0, "11.0 is outside the bounds [0, 10] of signal 'r'"),
    ("r", "11", "11.0 is outside the bounds [0, 10] of signal 'r'"),
    ("r", math.nan, "NaN is not allowed"), ("r", "nan", "'nan' is not allowed"),
    ("r", math.inf, "inf is not allowed"), ("r", "-Infinity", "'-Infinity' is not allowed"),
    ("r", "abc", "'abc' is not a number"), ("r", "1_0", "'1_0' is not a number"),
    ("r", True, "True is not a number"), ("r", "true", "'true' is not a number"),
    ("r", None, "no value"), ("r", "", "no value"),
    ("r", 10 ** 400, "a 401-digit integer is too large for a 64-bit float"),
    ("r", "1e999", "'1e999' is too large for a 64-bit float"),
    ("n", 3, 3.0), ("n", 3.0, 3.0), ("n", "3.00", 3.0), ("n", 0.5, "0.5 is not an integer"),
    ("n", "0.5", "0.5 is not an integer"),
    ("n", 20, "20.0 is outside the bounds [0, 9] of signal 'n'"),
    ("n", True, "True is not a number"), ("n", False, "False is not a number"),
    ("b", 1, 1.0), ("b", 0.0, 0.0), ("b", "1.00", 1.0), ("b", "TRUE", 1.0), ("b", "false", 0.0),
    ("b", True, 1.0), ("b", False, 0.0), ("b", 2, "2.0 is not a bool"),
    ("b", 0.5, "0.5 is not a bool"), ("b", "yes", "'yes' is not a number"),
    ("b", "-1", "-1.0 is not a bool"),
]


def _core(err: Exception, name: str) -> str:
    """The rule's own sentence, without the place (file, row, sample) or the hint."""
    if not isinstance(err, TraceError):          # tbtc's SampleError or the generated one
        return err.message
    assert isinstance(err, TraceError)
    text = err.diagnostics[0].message.split(f"column {name!r}: ", 1)[1]
    return re.sub(r" \(sample \d+( of stream \d+)?\)$", "", text)


def _sample(name: str, value: Any) -> dict[str, Any]:
    return {**GOOD, name: value}


def _gen() -> dict[str, Any]:
    ns: dict[str, Any] = {}
    exec(generate_python(SPEC), ns)   # noqa: S102 - our own generated module
    return ns


GEN = _gen()


def _eval_columns(name: str, value: Any, tmp: Path) -> float:
    return float(validate({k: [v] for k, v in _sample(name, value).items()}, SPEC.signals)[name][0])


def _json_file(name: str, value: Any, tmp: Path) -> float:
    path = tmp / "t.json"
    try:
        path.write_text(json.dumps({k: [v] for k, v in _sample(name, value).items()}))
    except (TypeError, ValueError):
        pytest.skip("not JSON")
    return float(load_trace(path, SPEC.signals)[name][0])


def _monitor(name: str, value: Any, tmp: Path) -> float:
    mon = SPEC.monitor()
    mon.update(_sample(name, value))
    return float(np.frombuffer(mon._samples)[SPEC.signal_names.index(name)])


def _batch(name: str, value: Any, tmp: Path) -> float:
    mon = SPEC.monitor(batch=2)
    sample = {k: [v, v] for k, v in _sample(name, value).items()}
    rows = mon._rows(sample, None)                 # the checked block the update uses
    mon.update(sample)
    return float(rows[0, SPEC.signal_names.index(name)])


def _reader(name: str, value: Any, tmp: Path) -> float:
    vals = SampleReader(SPEC.signals).values(_sample(name, value), 0)
    return vals[SPEC.signal_names.index(name)]


def _reward(name: str, value: Any, tmp: Path) -> float:
    gym = pytest.importorskip("gymnasium")
    from tbtc.rl.monitor_reward import MonitorReward

    class Still(gym.Env):
        observation_space, action_space = gym.spaces.Discrete(1), gym.spaces.Discrete(1)

        def reset(self, *, seed=None, options=None):
            return 0, {}

    env = MonitorReward(Still(), SPEC, lambda obs, info, env: _sample(name, value))
    env.reset()                                     # the reset sample, read by the wrapper
    return float(np.frombuffer(env.monitor._samples)[SPEC.signal_names.index(name)])


def _generated(name: str, value: Any, tmp: Path) -> float:
    GEN["Monitor"]().update(_sample(name, value))
    cols, _ = GEN["_columns"]({k: [v] for k, v in _sample(name, value).items()}, None, False)
    return float(cols[name][0])


def _csv_file(name: str, value: Any, tmp: Path) -> float:
    if not isinstance(value, str):
        pytest.skip("CSV cells are text")
    path = tmp / "t.csv"
    row = {k: str(v) for k, v in _sample(name, value).items()}
    path.write_text(",".join(row) + "\n" + ",".join(f'"{v}"' for v in row.values()) + "\n")
    return float(load_trace(path, SPEC.signals)[name][0])


def _stream(name: str, value: Any, tmp: Path) -> float:
    if not isinstance(value, str):
        pytest.skip("CSV cells are text")
    row = {k: str(v) for k, v in _sample(name, value).items()}
    text = ",".join(row) + "\n" + ",".join(f'"{v}"' for v in row.values()) + "\n"
    [(_, sample)] = list(read_rows(io.StringIO(text), "csv", SPEC.signals))
    return sample[name]


PATHS: dict[str, Callable[[str, Any, Path], float]] = {
    "eval columns": _eval_columns, "json file": _json_file, "csv file": _csv_file,
    "stream": _stream, "Monitor": _monitor, "BatchMonitor": _batch, "SampleReader": _reader,
    "reward wrapper": _reward, "generated module": _generated,
}


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("name, value, expected", TABLE)
def test_every_reader_applies_the_one_rule(tmp_path: Path, path: str, name: str, value: Any,
                                           expected: float | str) -> None:
    read = PATHS[path]
    if isinstance(expected, float):
        assert read(name, value, tmp_path) == expected
        return
    with pytest.raises((TraceError, SampleError, GEN["SampleError"])) as info:
        read(name, value, tmp_path)
    core = _core(info.value, name)
    assert expected in core
    reference = _core(_reference_error(name, value), name)
    assert core == reference, (path, core, reference)


def _reference_error(name: str, value: Any) -> SampleError:
    rule = rules(SPEC.signals)[SPEC.signal_names.index(name)]
    try:
        one_value(value, rule, False)
    except SampleError as err:
        return err
    raise AssertionError(f"{value!r} is accepted by the rule")


def test_out_of_bounds_is_accepted_everywhere_when_allowed(tmp_path: Path) -> None:
    sample = _sample("n", 20)
    assert validate({k: [v] for k, v in sample.items()}, SPEC.signals,
                    allow_out_of_bounds=True)["n"][0] == 20.0
    assert SPEC.monitor(allow_out_of_bounds=True).update(sample) is not None
    SPEC.monitor(batch=1, allow_out_of_bounds=True).update({k: [v] for k, v in sample.items()})
    text = "r,n,b\n1,20,1\n"
    assert list(read_rows(io.StringIO(text), "csv", SPEC.signals, allow_out_of_bounds=True))
    GEN["Monitor"](allow_out_of_bounds=True).update(sample)
    GEN["robustness"]({k: [v] for k, v in sample.items()}, allow_out_of_bounds=True)


def test_a_missing_signal_is_an_error_on_every_path() -> None:
    sample = {"r": 1.0, "b": 1}
    for run in (lambda: SPEC.monitor().update(sample),
                lambda: SPEC.monitor(batch=1).update(sample),
                lambda: SampleReader(SPEC.signals).values(sample),
                lambda: validate({k: [v] for k, v in sample.items()}, SPEC.signals),
                lambda: GEN["Monitor"]().update(sample),
                lambda: GEN["robustness"]({k: [v] for k, v in sample.items()})):
        with pytest.raises((TraceError, KeyError), match="'n'"):
            run()


def test_duplicate_headers_and_a_bom_are_one_rule_for_files_and_the_stream(tmp_path) -> None:
    dup = "r,n,n,b\n1,1,1,1\n"
    (tmp_path / "d.csv").write_text(dup)
    with pytest.raises(TraceError, match="appears twice in the header"):
        load_trace(tmp_path / "d.csv", SPEC.signals)
    with pytest.raises(TraceError, match="appears twice in the header"):
        list(read_rows(io.StringIO(dup), "csv", SPEC.signals))
    bom = "\ufeffr,n,b\n1,1,1\n"
    (tmp_path / "b.csv").write_text(bom, encoding="utf-8")
    assert load_trace(tmp_path / "b.csv", SPEC.signals).length == 1
    assert len(list(read_rows(io.StringIO(bom), "csv", SPEC.signals))) == 1


# --------------------------------------------------------------------- laws
_CELLS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-20, 20),
                   st.booleans(), st.none(),
                   st.sampled_from(["1", "0", "1.00", "true", "FALSE", "x", "", " 2 ", "nan",
                                    "1e999", "3.5", "-0"]))
_RULES = st.sampled_from([("s", "real", None, None), ("s", "real", -5.0, 5.0),
                          ("s", "int", 0.0, 9.0), ("s", "int", None, None),
                          ("s", "bool", None, None)])


@settings(max_examples=examples(300), deadline=None)
@given(st.lists(_CELLS, max_size=8), _RULES, st.booleans())
def test_the_column_rule_equals_the_per_sample_rule_on_every_cell(cells, rule, allow) -> None:
    first_error = None
    expected = []
    for i, cell in enumerate(cells):
        try:
            expected.append(one_value(cell, rule, allow, i))
        except SampleError as err:
            first_error = err
            break
    try:
        got = column_values(cells, rule, allow)
    except SampleError as err:
        assert first_error is not None and (err.index, err.message) == (first_error.index,
                                                                        first_error.message)
        return
    assert first_error is None and got.tolist() == expected


# the fast path converts numpy float64 (an element of an array) and float-sized ints itself
_FAST_CELLS = st.one_of(_CELLS, st.floats(allow_nan=True, allow_infinity=True).map(np.float64),
                        st.integers(-2 ** 1030, 2 ** 1030), st.sampled_from([0, 1, 9, 10]))


@settings(max_examples=examples(300), deadline=None)
@given(st.fixed_dictionaries({"r": _FAST_CELLS, "n": _FAST_CELLS, "b": _FAST_CELLS}))
def test_the_monitor_fast_path_accepts_only_what_the_rule_accepts(sample) -> None:
    fast = compile_reader(SPEC.signals)(sample)
    if fast is None:
        return
    want = SampleReader(SPEC.signals).values(sample)
    assert fast == want and all(type(v) is float for v in fast)
