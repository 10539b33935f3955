"""Design problems: ``Problem.value_and_grad_batch`` of P(ID at 2 km) in 5 parameters, first
call (trace, compile and run) and compiled calls, per checkout.

Each measurement is a new process (``--tree DIR`` puts another checkout of ttpjax first on
``PYTHONPATH``, so that commits are timed with the same interpreter); the checkouts and
scenarios are taken in turn, ``--rounds`` times, because the machine's noise between runs
is larger than most differences. A batch of 100 designs, +-20 % around the scenario's
values, the minimum of ``--calls`` compiled calls (default 5).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import _common as C

PARAMS = {
    "exp25-mwir": ["imager.f_number", "imager.focal_length_cm",
                   "imager.dstar_cm_sqrtHz_per_W", "imager.optics_transmission",
                   "target.size_m"],
    "report-4.5": ["imager.display.luminance_fL", "imager.display.magnification",
                   "imager.noise_psd_fL2_s_mrad2", "target.size_m", "target.contrast"],
}

WORKER = """
import json, sys, time
import numpy as np
from ttpjax import design
from ttpjax.scenarios import load_config
name, params, calls = sys.argv[1], sys.argv[2].split(","), int(sys.argv[3])
prob = design.Problem(load_config(name), "probability@2.0", params)
designs = np.array(prob.start) * np.random.default_rng(0).uniform(0.8, 1.2, (100, len(params)))
t0 = time.perf_counter(); prob.value_and_grad_batch(designs); first = time.perf_counter() - t0
times = []
for _ in range(calls):
    t0 = time.perf_counter(); prob.value_and_grad_batch(designs)
    times.append(time.perf_counter() - t0)
print(json.dumps({"first_s": first, "min_ms": 1e3 * min(times)}))
"""


def run(tree, name, calls):
    env = dict(os.environ)
    if tree:
        env["PYTHONPATH"] = tree + os.pathsep + env.get("PYTHONPATH", "")
    res = subprocess.run([sys.executable, "-c", WORKER, name, ",".join(PARAMS[name]), str(calls)],
                         env=env, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{tree or 'installed'} {name}: {res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main():
    p = C.parser(__doc__.splitlines()[0])
    p.add_argument("--tree", action="append", default=[],
                   help="checkouts to time (default: the installed ttpjax); repeatable")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--calls", type=int, default=5, help="compiled calls per process")
    args = p.parse_args()
    rows = []
    for r in range(args.rounds):
        for name in PARAMS:
            for tree in args.tree or [""]:
                out = run(tree, name, args.calls)
                rows.append({"round": r + 1, "scenario": name, "tree": tree or "installed",
                             **out})
                print(rows[-1], flush=True)
    C.table(rows, ["round", "scenario", "tree", "first_s", "min_ms"])
    C.finish("problem", args, {"rows": rows})


if __name__ == "__main__":
    main()
