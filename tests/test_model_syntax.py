"""The ``--model`` string form builds each kind of dynamics, and its errors show the form."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tbtc.errors import UsageError
from tbtc.milp.dynamics import LTI, Dubins, Grid, SingleIntegrator
from tbtc.model_syntax import parse_model

ROOT = Path(__file__).resolve().parent.parent
MAPS = ROOT / "examples" / "maps"


def test_parse_model_builds_each_kind(tmp_path: Path) -> None:
    g = parse_model("grid:grid10.txt,stay=false", base=MAPS)
    assert isinstance(g, Grid) and not g.stay and g.obstacles.shape == (10, 10)
    i = parse_model("integrator:v=0.5,dt=0.1,signals=px+py")
    assert isinstance(i, SingleIntegrator) and (i.v, i.dt, i.signals) == (0.5, 0.1, ("px", "py"))
    d = parse_model("dubins: v=1, w=0.5, dt=0.2, heading=theta")
    assert isinstance(d, Dubins) and (d.v, d.w, d.dt, d.heading) == (1, 0.5, 0.2, "theta")
    (tmp_path / "m.json").write_text(json.dumps(
        {"signals": ["p"], "A": [[1]], "B": [[1]], "u_min": [-1], "u_max": [1]}))
    assert isinstance(parse_model(f"lti:{tmp_path / 'm.json'}"), LTI)


@pytest.mark.parametrize("text, match", [
    ("boat:v=1", "unknown dynamics model 'boat'"),
    ("grid10.txt", "lacks its kind"),
    ("integrator:v=1", "needs dt"),
    ("integrator:v=1,dt=0.1,w=3", "no parameter 'w'"),
    ("integrator:v=fast,dt=0.1", "v='fast' is not a number"),
    ("integrator:v=1,v=2,dt=1", "given twice"),
    ("integrator:v,dt=1", "not key=value"),
    ("integrator:v=-1,dt=1", "v >= 0"),
    ("dubins:v=1,dt=1", "needs w"),
    ("grid:", "needs a file"),
    ("grid:missing.txt", "does not exist"),
    ("grid:grid10.txt,stay=maybe", "not true or false"),
    ("lti:missing.json", "does not exist"),
])
def test_parse_model_errors_show_the_expected_form(text: str, match: str) -> None:
    with pytest.raises(UsageError, match=re.escape(match)) as info:
        parse_model(text, base=MAPS)
    assert info.value.hint is None or info.value.hint.startswith("write ")
