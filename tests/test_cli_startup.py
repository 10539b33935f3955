"""The command line starts without JAX, and the program keeps a persistent compile cache."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ttpjax._compile_cache import COMPILE_CACHE_ENV, compile_cache_dir

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, **env) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter that imports this tree's ttpjax."""
    environ = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=environ, timeout=120, check=False)


def test_help_does_not_import_jax():
    """``ttpjax --help`` (the program's own path: main() on sys.argv) never imports JAX."""
    out = _python(
        "import sys\n"
        "from ttpjax.cli import main\n"
        "sys.argv = ['ttpjax', '--help']\n"
        "try:\n"
        "    main()\n"
        "except SystemExit as e:\n"
        "    assert e.code == 0, e.code\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('jax', 'jaxlib', 'equinox'))\n"
        "print('JAXMODULES', bad)\n")
    assert out.returncode == 0, out.stderr
    assert "JAXMODULES []" in out.stdout, out.stdout[-500:]
    assert COMPILE_CACHE_ENV in out.stdout  # the epilog documents the variable


def test_public_names_load_lazily_with_float64():
    """``import ttpjax`` is cheap; the first public name loads its module, float64 on."""
    out = _python(
        "import sys, ttpjax\n"
        "assert 'jax' not in sys.modules\n"
        "assert 'evaluate' in dir(ttpjax) and 'evaluate' in ttpjax.__all__\n"
        "f = ttpjax.evaluate\n"
        "import jax, jax.numpy as jnp\n"
        "assert jax.config.jax_enable_x64\n"
        "assert jnp.asarray(1.0).dtype == jnp.float64\n"
        "try:\n"
        "    ttpjax.no_such_name\n"
        "except AttributeError as e:\n"
        "    print('OK', e)\n")
    assert out.returncode == 0, out.stderr
    assert "OK module 'ttpjax' has no attribute 'no_such_name'" in out.stdout


@pytest.mark.parametrize("module", ["imagers"] + [pytest.param(m, marks=pytest.mark.slow)
                                                 for m in ("noise", "mtf", "_dispatch")])
def test_any_way_in_turns_float64_on(module):
    """Importing one physics module alone (not through ttpjax's top level) gives float64."""
    out = _python(f"from ttpjax import {module}\nimport jax\nprint(jax.config.jax_enable_x64)")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "True"


@pytest.mark.parametrize(("environ", "expected"), [
    ({}, Path.home() / ".cache" / "ttpjax" / "jax"),
    ({"XDG_CACHE_HOME": ""}, Path.home() / ".cache" / "ttpjax" / "jax"),
    ({"XDG_CACHE_HOME": "/var/cache/me"}, Path("/var/cache/me/ttpjax/jax")),
    ({COMPILE_CACHE_ENV: "/tmp/elsewhere", "XDG_CACHE_HOME": "/x"}, Path("/tmp/elsewhere")),
    ({COMPILE_CACHE_ENV: "~/c"}, Path.home() / "c"),
    ({COMPILE_CACHE_ENV: ""}, Path.home() / ".cache" / "ttpjax" / "jax"),
    ({COMPILE_CACHE_ENV: "0"}, None),
    ({COMPILE_CACHE_ENV: "off"}, None),
    ({COMPILE_CACHE_ENV: "OFF"}, None),
    ({COMPILE_CACHE_ENV: "false"}, None),
])
def test_compile_cache_dir_from_environment(environ, expected):
    env = {"HOME": str(Path.home()), **environ}
    assert compile_cache_dir(env) == expected


def test_program_sets_the_cache_starts_no_backend_and_off_leaves_it_unset(tmp_path):
    """main() as the program points JAX's cache at TTPJAX_COMPILE_CACHE (``off`` sets none)
    and, setting up the cache and the program store, starts no JAX backend, so that a
    command (``sweep``) can still split the CPU into devices."""
    code = ("import sys, jax\n"
            "from ttpjax import cli\n"
            "sys.argv = ['ttpjax', 'scenarios']\n"
            "assert cli.main() == 0\n"
            "print('CACHE', jax.config.jax_compilation_cache_dir)\n"
            "jax.config.update('jax_num_cpu_devices', 2)\n"
            "print('DEVICES', len(jax.devices('cpu')))\n")
    on = _python(code, **{COMPILE_CACHE_ENV: str(tmp_path / "c")})
    assert on.returncode == 0, on.stderr
    assert f"CACHE {tmp_path / 'c'}" in on.stdout
    assert "DEVICES 2" in on.stdout
    off = _python(code, **{COMPILE_CACHE_ENV: "off"})
    assert off.returncode == 0, off.stderr
    assert "CACHE None" in off.stdout


def test_cache_keeps_small_cpu_programs(tmp_path):
    """With the cache settings, even a tiny CPU program is written to the cache directory."""
    out = _python(
        "import sys, jax, jax.numpy as jnp\n"
        "from ttpjax._compile_cache import compile_cache_settings\n"
        f"for k, v in compile_cache_settings({str(tmp_path)!r}).items():\n"
        "    jax.config.update(k, v)\n"
        "print(jax.jit(lambda x: jnp.sin(x) * 2.0)(jnp.arange(3.0)))\n")
    assert out.returncode == 0, out.stderr
    assert any(tmp_path.iterdir()), "nothing written to the compile cache"


@pytest.mark.slow
def test_second_run_reads_its_programs_and_prints_the_same(tmp_path):
    """The program's second ``evaluate`` reads the programs the first stored (none is
    traced: JAX logs no trace of the model) and prints the same table."""
    code = ("import sys\n"
            "from ttpjax.cli import main\n"
            "sys.argv = ['ttpjax', 'evaluate', 'report-4.5']\n"
            "sys.exit(main())\n")
    env = {COMPILE_CACHE_ENV: str(tmp_path / "c"), "JAX_LOG_COMPILES": "1"}
    first, second = _python(code, **env), _python(code, **env)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert first.stdout == second.stdout
    assert list((tmp_path / "c" / "ttpjax-programs").glob("*.ttpjax-program"))
    assert "Finished tracing _range_independent_terms" in first.stderr
    assert "_range_independent_terms" not in second.stderr
    assert "_evaluate_compiled" not in second.stderr
