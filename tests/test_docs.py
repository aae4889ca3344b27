"""Every code sample of docs/language.md and README.md runs, and says what it shows.

A fenced block's info string says how it is run, in a scratch folder that holds copies of
the repository's ``specs/`` and ``examples/`` (traces and maps), so samples may write files:

* ``tbt``: a spec that ``tbtc check`` accepts (imports resolve from the scratch folder);
* ``tbt-error``: a spec that ``tbtc check`` rejects; the ``text`` block right after it is
  exactly what ``tbtc check example.tbt`` prints on stderr;
* ``python``: run in one namespace per document;
* ``sh``: every line (``\\`` continues a line) runs in bash with ``tbtc`` on PATH and must exit
  0, or N where the line ends in ``# exit N``;
* ``console``: ``$ COMMAND`` lines run as in ``sh``; the lines below each one are its output
  (stdout and stderr), exactly;
* ``text``: output or notation, not run.

The python, sh and console blocks of a document run in its order, in one scratch folder, as a
reader would type them: a sample may use what an earlier one wrote or defined.

docs/language.md may hold no other kind of block; README.md's unmarked blocks are
illustrations.
"""
from __future__ import annotations

import os
import re
import shutil
import stat
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tbtc.check import check_file

ROOT = Path(__file__).resolve().parent.parent
DOCS = ("docs/language.md", "README.md")
RUN = ("tbt", "tbt-error", "python", "sh", "console")
KINDS = (*RUN, "text")
FENCE = re.compile(r"^```\s*([\w-]*)\s*$")
EXIT = re.compile(r"#\s*exit\s+(\d+)\s*$")
TIMEOUT_S = 120


@dataclass(frozen=True)
class Block:
    doc: str
    kind: str
    text: str
    line: int                           # of the opening fence, 1-based

    @property
    def where(self) -> str:
        return f"{self.doc}:{self.line}"


def blocks(doc: str) -> list[Block]:
    """The fenced blocks of a Markdown file, in order."""
    out: list[Block] = []
    lines = (ROOT / doc).read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if m is None:
            i += 1
            continue
        end = next((j for j in range(i + 1, len(lines)) if lines[j].startswith("```")), None)
        assert end is not None, f"{doc}:{i + 1}: a code block is never closed"
        out.append(Block(doc, m.group(1), "\n".join(lines[i + 1:end]) + "\n", i + 1))
        i = end + 1
    return out


def cases(kind: str) -> list[pytest.param]:
    return [pytest.param(b, id=b.where) for doc in DOCS for b in blocks(doc) if b.kind == kind]


@pytest.fixture
def scratch(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A folder with specs/ and examples/traces, examples/maps, and ``tbtc`` on PATH."""
    shutil.copytree(ROOT / "specs", tmp_path / "specs")
    for sub in ("traces", "maps"):
        shutil.copytree(ROOT / "examples" / sub, tmp_path / "examples" / sub)
    shim = tmp_path / ".bin" / "tbtc"
    shim.parent.mkdir()
    shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" -c '
                    f'"import sys; from tbtc.cli import main; sys.exit(main())" "$@"\n')
    shim.chmod(shim.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("PATH", f"{shim.parent}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def shell(command: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["bash", "-c", command], cwd=cwd, capture_output=True, text=True,
                          timeout=TIMEOUT_S)


def commands(text: str) -> list[str]:
    """A sh block's commands: ``\\``-continued lines joined, blank and comment lines dropped."""
    out, pending = [], ""
    for line in text.splitlines():
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        line, pending = pending + line, ""
        if line.strip() and not line.lstrip().startswith("#"):
            out.append(line.strip())
    return out


def run_python(block: Block, namespace: dict[str, object]) -> None:
    # padded so that a traceback names the line of the document
    code = compile("\n" * block.line + block.text, str(ROOT / block.doc), "exec")
    exec(code, namespace)  # noqa: S102 - the samples are this repository's own text


def run_sh(block: Block, cwd: Path) -> None:
    for command in commands(block.text):
        m = EXIT.search(command)
        want = int(m.group(1)) if m else 0
        res = shell(command, cwd)
        assert res.returncode == want, \
            f"{block.where}: `{command}` exited {res.returncode}\n{res.stdout}{res.stderr}"


def run_console(block: Block, cwd: Path) -> None:
    steps: list[tuple[str, list[str]]] = []
    for line in block.text.splitlines():
        if line.startswith("$ "):
            steps.append((line[2:], []))
        else:
            assert steps, f"{block.where}: a console block starts with a `$ ` line"
            steps[-1][1].append(line)
    for command, shown in steps:
        m = EXIT.search(command)
        res = shell(f"{{ {EXIT.sub('', command)}\n}} 2>&1", cwd)
        assert res.returncode == (int(m.group(1)) if m else 0), \
            f"{block.where}: `{command}` exited {res.returncode}\n{res.stdout}"
        assert res.stdout.rstrip("\n") == "\n".join(shown).rstrip("\n"), \
            f"{block.where}: `{command}` prints\n{res.stdout}"


# --------------------------------------------------------------------- the blocks
def test_docs_hold_only_blocks_the_tests_know() -> None:
    found = blocks("docs/language.md")
    assert found, "docs/language.md has no code blocks"
    assert [b.where for b in found if b.kind not in KINDS] == []
    for b, after in zip(found, [*found[1:], None]):
        if b.kind == "tbt-error":
            assert after is not None and after.kind == "text", \
                f"{b.where}: a tbt-error block must be followed by a text block (its error)"


def test_the_readme_marks_its_samples_to_be_run() -> None:
    kinds = {b.kind for b in blocks("README.md")}
    assert {"tbt", "python", "sh"} <= kinds


@pytest.mark.parametrize("block", cases("tbt"))
def test_tbt_sample_checks(block: Block, scratch: Path) -> None:
    path = scratch / "example.tbt"
    path.write_text(block.text, encoding="utf-8")
    check_file(path)


@pytest.mark.parametrize("block", cases("tbt-error"))
def test_tbt_error_sample_fails_with_the_message_shown(block: Block, scratch: Path) -> None:
    found = blocks(block.doc)
    expected = found[found.index(block) + 1].text
    (scratch / "example.tbt").write_text(block.text, encoding="utf-8")
    res = shell("tbtc check example.tbt", scratch)
    assert res.returncode == 1, f"{block.where}: {res.stdout}{res.stderr}"
    assert res.stderr == expected, f"{block.where}: tbtc check prints\n{res.stderr}"


@pytest.mark.parametrize("doc", DOCS)
def test_samples_run_in_order_as_a_reader_types_them(doc: str, scratch: Path) -> None:
    namespace: dict[str, object] = {"__name__": "__docs__"}
    for block in blocks(doc):
        if block.kind == "python":
            run_python(block, namespace)
        elif block.kind == "sh":
            run_sh(block, scratch)
        elif block.kind == "console":
            run_console(block, scratch)
