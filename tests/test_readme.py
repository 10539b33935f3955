"""The README's quickstarts run as written: every ```python block, and the CLI block's lines."""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()

PYTHON_BLOCKS = re.findall(r"^```python\n(.*?)^```", README, re.M | re.S)
#: The CLI quickstart: the first ```sh block after its heading; each line is one command.
CLI_BLOCK = re.search(r"^## CLI quickstart\n.*?^```sh\n(.*?)^```", README, re.M | re.S)
CLI_LINES = [line for line in (CLI_BLOCK.group(1) if CLI_BLOCK else "").splitlines()
             if line.startswith("ttpjax ")]


def _command(line: str) -> str:
    """A CLI line without its comment."""
    return " ".join(shlex.split(line, comments=True))


#: The CLI lines the default run keeps (they compile nothing); the others are slow.
CHEAP = {"ttpjax scenarios show exp25-mwir", "ttpjax init my-camera --from exp25-mwir"}


def test_readme_has_the_quickstarts():
    assert len(PYTHON_BLOCKS) >= 2
    assert CHEAP <= {_command(c) for c in CLI_LINES}
    assert len(CLI_LINES) >= 4
    assert "make demo" in README and "make test" in README and "pip install -e ." in README
    assert len(README.splitlines()) <= 150


def _block_marks(i):
    """The first Python block (evaluate, grad, R50) runs by default; the design search,
    which compiles a reverse-mode model and its solver, is slow."""
    return [pytest.mark.slow] if "optimize(" in PYTHON_BLOCKS[i] else []


@pytest.mark.parametrize("index", [pytest.param(i, marks=_block_marks(i))
                                   for i in range(len(PYTHON_BLOCKS))])
def test_python_block_runs(index, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # a block may write files
    exec(compile(PYTHON_BLOCKS[index], f"README.md python block {index}", "exec"), {})
    out = capsys.readouterr().out
    assert out.strip(), "the block prints its results"
    assert "nan" not in out.lower()


def _run_cli(line, tmp_path):
    argv = shlex.split(line, comments=True)
    # the program's compile cache is the test run's (tests/conftest.py), not the user's
    env = {**os.environ, "PYTHONPATH": str(ROOT),
           "TTPJAX_COMPILE_CACHE": os.environ["TTPJAX_TEST_COMPILATION_CACHE"]}
    return subprocess.run([sys.executable, "-m", "ttpjax", *argv[1:]], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600, check=False)


@pytest.mark.parametrize("line", [
    pytest.param(c, marks=[] if _command(c) in CHEAP else [pytest.mark.slow])
    for c in CLI_LINES])
def test_cli_line_runs(line, tmp_path):
    out = _run_cli(line, tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip()
