"""Command-line wall times: ``ttpjax --help``, ``evaluate``, ``gradient``, ``sweep`` and
``demo``, cold and with the compile cache warm.

Each command runs as a new process, as a user runs it. "cold" is the first run with an
empty compile cache (``TTPJAX_COMPILE_CACHE`` pointed at a fresh folder), "warm" the same
command again with that cache. Each row gives the wall time and the CPU time (user +
system, of the command's process), which varies less than the wall time on a shared
machine. ``--tree DIR`` times another checkout of ttpjax (put first
on ``PYTHONPATH``) with the same interpreter, so that two commits can be timed in one run
(a tree without the cache runs "warm" as cold again).
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time

import _common as C

COMMANDS = {
    "help": ["--help"],
    "evaluate": ["evaluate", "exp25-mwir"],
    "gradient": ["gradient", "exp25-mwir", "--objective", "range@0.5", "--params",
                 "imager.f_number"],
    "sweep": ["sweep", "exp25-mwir", "--grid", "imager.f_number=1.4:3:100", "--grid",
              "imager.pitch_um=28.5:45:100", "--no-progress"],
    "demo": ["demo", "--out", "{out}"],  # what `make demo` runs after installing
}


def run(tree, args, cache):
    env = dict(os.environ, TTPJAX_COMPILE_CACHE=cache)
    if tree:
        env["PYTHONPATH"] = tree + os.pathsep + env.get("PYTHONPATH", "")
    code = "import sys; from ttpjax.cli import main; sys.exit(main())"
    with tempfile.TemporaryDirectory() as out:
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-c", code, *(a.format(out=out) for a in args)],
                             env=env, capture_output=True, text=True,
                             cwd=tempfile.gettempdir())
        elapsed = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise RuntimeError(f"{args}: exit {res.returncode}: {res.stderr[-2000:]}")
    return elapsed, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def main():
    p = C.parser(__doc__.splitlines()[0])
    p.add_argument("--tree", action="append", default=[],
                   help="checkouts to time (default: the installed ttpjax); repeatable")
    p.add_argument("--commands", default=",".join(COMMANDS))
    args = p.parse_args()
    trees = args.tree or [""]
    rows = []
    for name in args.commands.split(","):
        for tree in trees:
            with tempfile.TemporaryDirectory() as cache:
                cold, cold_cpu = run(tree, COMMANDS[name], cache)
                warm, warm_cpu = run(tree, COMMANDS[name], cache)
            rows.append({"command": name, "tree": tree or "installed", "cold_s": cold,
                         "warm_s": warm, "cold_cpu_s": cold_cpu, "warm_cpu_s": warm_cpu})
            print(f"{name} [{tree or 'installed'}]: cold {cold:.2f} s ({cold_cpu:.2f} s CPU), "
                  f"warm {warm:.2f} s ({warm_cpu:.2f} s CPU)", flush=True)
    C.table(rows, ["command", "tree", "cold_s", "warm_s", "cold_cpu_s", "warm_cpu_s"])
    C.finish("cli", args, {"rows": rows})


if __name__ == "__main__":
    main()
