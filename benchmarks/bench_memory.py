"""Memory: peak resident memory of a 100 000-design sweep with chunking (fresh process).

Each case runs ``ttpjax.sweep.sweep`` in its own subprocess (32 ranges, 5 parameters,
output ``probability`` only) and reports ru_maxrss. Comparing 10 000 and 100 000 designs at
the same chunk size shows that the peak is set by the chunk, not the sweep length (the
output itself is 100 000 x 32 x 8 B = 25.6 MB). Every case runs on 1 JAX CPU device and on
one per core (``--cpu-devices``).
"""

from __future__ import annotations

import json
import subprocess
import sys

import _common as C

CHILD = r"""
import json, sys, time
sys.path.insert(0, "benchmarks")
import _common as C
import numpy as np, ttpjax
from ttpjax.scenarios import load_config
from ttpjax.sweep import sweep, use_cpu_devices
name, n, chunk, devices = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
use_cpu_devices(devices)
base = C.peak_rss_mib()
cfg = load_config(name)
paths, nominal = C.design_params(name, cfg)
theta = C.design_batch(nominal, n)
t0 = time.perf_counter()
out = sweep(cfg, {p: theta[:, i] for i, p in enumerate(paths)}, ranges_km=C.ranges_32(name),
            chunk_size=chunk, outputs=("probability",), progress=False)
dt = time.perf_counter() - t0
print(json.dumps({"scenario": name, "designs": n, "chunk": chunk, "cpu_devices": devices,
                  "seconds": dt,
                  "designs_per_s_incl_compile": n / dt,
                  "compile_s": sweep.last_info["compile_seconds"],
                  "rss_after_import_mib": base, "peak_rss_mib": C.peak_rss_mib(),
                  "finite": bool(np.all(np.isfinite(out["probability"])))}))
"""


def main():
    p = C.parser(__doc__.splitlines()[0])
    p.add_argument("--cases", default="10000:1024,100000:1024,100000:256,100000:128")
    p.add_argument("--cpu-devices", default="1,2",
                   help="JAX CPU device counts to run every case with (ttpjax.sweep."
                        "use_cpu_devices)")
    args = p.parse_args()
    cases = [tuple(int(v) for v in c.split(":")) for c in args.cases.split(",")]
    counts = [int(v) for v in args.cpu_devices.split(",")]
    if args.quick:
        cases = [(2000, 256), (10000, 256)]
    notes = {}
    rows = []
    for name in C.available_scenarios(notes):
        for (n, chunk), devices in ((c, d) for c in cases for d in counts):
            proc = subprocess.run([sys.executable, "-c", CHILD, name, str(n), str(chunk),
                                   str(devices)],
                                  cwd=C.ROOT, capture_output=True, text=True, timeout=3600)
            if proc.returncode != 0:
                print(proc.stderr[-2000:])
                raise SystemExit(f"{name} {n}: failed")
            row = json.loads(proc.stdout.strip().splitlines()[-1])
            rows.append(row)
            print(row, flush=True)
    C.table(rows, ["scenario", "designs", "chunk", "cpu_devices", "seconds",
                   "rss_after_import_mib", "peak_rss_mib"])
    C.finish("memory", args, {"rows": rows, "notes": notes})


if __name__ == "__main__":
    main()
