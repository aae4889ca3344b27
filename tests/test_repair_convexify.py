"""The landmark's sequential convexification (tbtc.milp.convexify): clustered disks, reverse
Dubins, stalls (status "stalled", the full encoding's budget after one; more in
test_repair_stuck.py), and every repaired trace checked by the reference evaluator."""
from __future__ import annotations

import numpy as np
import pytest
from budget import examples
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tbtc
from tbtc.eval.reference import robustness as reference
from tbtc.milp.encode import DEFAULT_MARGIN
from tbtc.milp.repair import repair
from tbtc.milp.witness_rows import Pass, cluster_sides
from tbtc.models import Dubins, Product, SingleIntegrator, parse_model


def _field(k: int) -> str:
    return (f"const K = {k}\nsignal x, y : real in [-4, 4]\nsignal hx[K], hy[K] : real\n"
            "tbt main = par[2](F (x >= 1.4), G (all i in 0..K - 1: "
            "hypot(x - hx[i], y - hy[i]) > 0.2))\n")


def _columns(n: int, centres, heading: float = 0.0, y0: float = 0.0) -> dict:
    x = np.linspace(-1.5, 1.5, n)
    d = {"x": x, "y": np.full(n, y0), "heading": np.full(n, heading)}
    for i, (cx, cy) in enumerate(centres):
        d[f"hx[{i}]"], d[f"hy[{i}]"] = np.full(n, cx), np.full(n, cy)
    return d


def test_overlapping_disks_are_passed_on_one_side():
    """A straight line through the overlap of two disks (centres 0.3 apart, radius 0.2):
    each disk's own tilt would push the pass towards the other; one side for both is a
    path round the pair, which the repair finds and the reference evaluator confirms."""
    centres = [(0.0, 0.12), (0.0, -0.15)]
    d = _columns(120, centres)
    spec = tbtc.loads(_field(2))
    res = repair(spec, d, Dubins(v=2.0, w=3.0, dt=0.025, steer=0.6), method="landmark",
                 time_limit=20)
    assert res.status == "repaired"
    assert res.solver_stats.get("landmark") == "witness atoms"
    cols = {k: np.asarray(res.trace[k]) for k in res.trace.names}
    assert reference(spec.tree(), cols) >= DEFAULT_MARGIN
    x, y = cols["x"], cols["y"]
    side = np.sign(y[np.argmin(np.abs(x))])
    for cx, cy in centres:                # both disks on the same side of the path
        assert np.sign(cy - y[np.argmin(np.abs(x - cx))]) == -side


def test_cluster_sides_unify_the_passes_of_overlapping_disks_only():
    kw = dict(plane=(("x", 1.0), ("y", 1.0)), need=0.21, normal=(0.0, 1.0))
    a = Pass(("a",), 10, 20, centre=(0.0, 0.12), point=(0.0, 0.0), side=-1.0, **kw)
    b = Pass(None, 8, 22, centre=(0.0, -0.15), point=(0.0, 0.0), side=0.0, **kw)
    assert cluster_sides([a, b]) == {("a",): 1.0}        # round the pair's top... or bottom
    far = Pass(None, 8, 22, centre=(0.0, -0.5), point=(0.0, 0.0), side=0.0, **kw)
    assert cluster_sides([a, far]) == {}                 # a gap between them: its own side
    later = Pass(None, 40, 50, centre=(0.0, -0.15), point=(0.0, 0.0), side=0.0, **kw)
    assert cluster_sides([a, later]) == {}               # another time: another pass


def test_reverse_dubins_follows_a_recording_that_backs_up():
    """The recording drives backwards (its heading points the other way): a car whose speed
    is >= 0 cannot follow it; with reverse=True the repair follows it round the disk."""
    d = _columns(100, [(0.0, 0.05)], heading=np.pi)
    spec = tbtc.loads(_field(1))
    res = repair(spec, d, Dubins(v=2.0, w=3.0, dt=0.025, steer=0.5, reverse=True),
                 method="landmark", time_limit=20)
    assert res.status == "repaired"
    cols = {k: np.asarray(res.trace[k]) for k in res.trace.names}
    assert reference(spec.tree(), cols) >= DEFAULT_MARGIN
    fwd = repair(spec, d, Dubins(v=2.0, w=3.0, dt=0.025, steer=0.5), method="landmark",
                 time_limit=5)
    assert fwd.status != "repaired"


def test_reverse_is_parsed():
    assert parse_model("dubins:v=1,w=2,dt=0.1,reverse=true").reverse is True
    assert parse_model("dubins:v=1,w=2,dt=0.1").reverse is False


@st.composite
def _scenes(draw):
    k = draw(st.integers(1, 8))
    centres = [(draw(st.floats(-1.0, 1.0)), draw(st.floats(-0.4, 0.4))) for _ in range(k)]
    n = draw(st.integers(30, 90))
    y0 = draw(st.floats(-0.2, 0.2))
    model = draw(st.sampled_from(["integrator", "dubins", "reverse", "product"]))
    return centres, n, y0, model


@settings(max_examples=examples(20, 12), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(_scenes())
def test_a_repaired_trace_satisfies_the_spec_per_the_reference_evaluator(scene):
    """Random disk fields (overlapping ones too) across a straight recording, under the
    integrator, (reverse) Dubins and a product of two cars: whatever the status, a repaired
    trace has ρ ≥ margin per the reference evaluator and the model's signals only changed."""
    centres, n, y0, kind = scene
    spec_text = _field(len(centres))
    d = _columns(n, centres, heading=np.pi if kind == "reverse" else 0.0, y0=y0)
    dt = 3.0 / n
    if kind == "integrator":
        model = SingleIntegrator(v=3.0, dt=dt)
    elif kind == "product":
        spec_text = spec_text.replace("signal x, y", "signal x, y, u, w").replace(
            "tbt main = par[2](", "tbt main = par[3](F (u >= 1.4), ")
        d = dict(d, u=d["x"].copy(), w=d["y"] + 1.0, heading2=d["heading"].copy())
        model = Product(Dubins(2.0, 3.0, dt, ("x", "y"), "heading", steer=0.5),
                        Dubins(2.0, 3.0, dt, ("u", "w"), "heading2", steer=0.5))
    else:
        model = Dubins(v=2.0, w=3.0, dt=dt, steer=0.5, reverse=kind == "reverse")
    spec = tbtc.loads(spec_text)
    res = repair(spec, d, model, method="landmark", time_limit=10)
    if res.status not in ("repaired", "unchanged"):
        return
    cols = {k: np.asarray(res.trace[k]) for k in res.trace.names}
    assert reference(spec.tree(), cols) >= DEFAULT_MARGIN
    for k in cols:
        if k not in model.signals:
            np.testing.assert_array_equal(cols[k], np.asarray(d[k], dtype=float))


def _solves(monkeypatch) -> list[str]:
    """Every LP/MILP solve, in order: "convexify" for the landmark's rounds, "full" after."""
    import tbtc.milp.convexify as convexify_module
    import tbtc.milp.strategies as strategies_module

    calls: list[str] = []
    for module, tag in ((convexify_module, "convexify"), (strategies_module, "full")):
        real = module.solve_exact

        def counted(*args, _real=real, _tag=tag, **kwargs):
            calls.append(_tag)
            return _real(*args, **kwargs)
        monkeypatch.setattr(module, "solve_exact", counted)
    return calls


def _blocked() -> tuple:
    """A disk on a straight recording that the car, its headings fixed, cannot leave: the
    elastic landmark's violation stops shrinking, whatever the linearization."""
    return tbtc.loads(_field(1)), _columns(30, [(0.0, 0.0)]), Dubins(v=2.0, w=3.0, dt=0.1)


def test_a_repair_that_stalls_ends_stalled_and_solves_nothing_after_the_stall(monkeypatch):
    """Without the full encoding's budget (FALLBACK = 0) the rounds whose violation did not
    shrink (the recording's, then those with its pass on the other side) are the last
    solves: status "stalled", its reason in the stats and the message."""
    import tbtc.milp.repair as repair_module

    monkeypatch.setattr(repair_module, "FALLBACK", 0.0)
    calls = _solves(monkeypatch)
    spec, d, model = _blocked()
    res = repair(spec, d, model, method="landmark", time_limit=600)
    assert res.status == "stalled" and not res.ok
    assert res.solver_stats["stalled"] == "no progress"
    assert "stopped shrinking" in res.message and res.trace is not None
    violation = res.solver_stats["violation"]
    assert violation[-1] > (1 - 0.02) * violation[-2]            # the stall, as stated
    assert res.solver_stats["flips"] >= 1           # the pass went round its other side too
    assert calls == ["convexify"] * (res.solver_stats["rounds"] +
                                     res.solver_stats["flip_rounds"])   # nothing after it
    with pytest.raises(tbtc.RepairFailed, match="stalled"):
        res.raise_for_status()


def test_after_a_stall_the_full_encoding_gets_its_share_of_the_limit_only(monkeypatch):
    """With the default budget the full encoding's landmarks run after the stall (and only
    then), on a deadline FALLBACK of the limit away, not at the end of the limit."""
    import time

    import tbtc.milp.repair as repair_module
    import tbtc.milp.strategies as strategies_module

    calls = _solves(monkeypatch)
    budgets = []
    real = strategies_module.Landmarks.apply

    def landmarks(p, skip_first=False):
        budgets.append(p.deadline - time.perf_counter())
        return real(p, skip_first=skip_first)
    monkeypatch.setattr(repair_module.Landmarks, "apply", staticmethod(landmarks))
    spec, d, model = _blocked()
    res = repair(spec, d, model, method="landmark", time_limit=4.0)
    assert res.status in ("stalled", "infeasible")     # the full encoding may prove it
    assert len(budgets) == 1 and budgets[0] <= repair_module.FALLBACK * 4.0
    first_full = calls.index("full")
    assert set(calls[:first_full]) == {"convexify"} and set(calls[first_full:]) == {"full"}
    if res.status == "stalled":
        assert "nor did the full encoding's landmarks in their 25 % of the time limit" in \
            res.message
