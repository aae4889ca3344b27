"""Packaging: the grammar ships inside the wheel and an installed wheel loads it from there."""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                           "-q", "-w", str(out), str(ROOT)], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail(f"building the wheel failed:\n{proc.stderr}")
    return next(out.glob("tbtc-*.whl"))


def test_wheel_contains_the_grammar_and_the_console_script(wheel):
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        assert "tbtc/grammar/tbt.lark" in names
        assert zf.read("tbtc/grammar/tbt.lark") == (ROOT / "grammar" / "tbt.lark").read_bytes()
        entry = next(n for n in names if n.endswith("entry_points.txt"))
        assert "tbtc = tbtc.cli:main" in zf.read(entry).decode()


def test_installed_wheel_parses_with_its_packaged_grammar(wheel, tmp_path):
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(tmp_path)
    code = ("import tbtc, tbtc.syntax.parser as p; from importlib import resources; "
            "g = resources.files('tbtc').joinpath('grammar/tbt.lark'); "
            "assert g.is_file() and str(g).startswith(%r), g; "
            "print(tbtc.loads('signal x : real\\ntbt main = G x > 0').trees)" % str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, env={"PYTHONPATH": str(tmp_path), "PATH": ""})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "['main']"
