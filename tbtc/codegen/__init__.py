"""Code generators: a spec's tree as a standalone Python module, a gymnasium wrapper, or JSON.

>>> import tbtc
>>> spec = tbtc.loads("signal x : real\\ntbt main = F x > 2")
>>> ns = {}
>>> exec(generate_python(spec), ns)
>>> ns["robustness"]({"x": [0.0, 1.0, 3.5]})
1.5
"""
from __future__ import annotations

from tbtc.codegen.gym import generate_gym
from tbtc.codegen.json_ir import generate_json, spec_from_json
from tbtc.codegen.python import generate_python

__all__ = ["generate_python", "generate_gym", "generate_json", "spec_from_json", "TARGETS"]

TARGETS = ("python", "gym", "json")
