"""Shared benchmark helpers: machine/version record, min/median timing, --json output.

Every benchmark prints a small table and, with ``--json PATH``, writes
``{"benchmark", "machine", "results"}``. Timings are of *compiled* calls: the first call
(compile + run) is timed separately, then ``repeats`` calls give the minimum and median.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_info() -> dict:
    """Cores, CPU model, load, versions of python/jax/jaxlib/numpy, devices and the date."""
    import jax
    import jaxlib
    import numpy as np

    try:
        import ttpjax

        ttp_version = ttpjax.__version__
    except Exception:  # pragma: no cover
        ttp_version = "?"
    info = {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "cores": os.cpu_count(),
        "cpu_model": cpu_model(),
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "numpy": np.__version__,
        "ttpjax": ttp_version,
        "devices": [str(d) for d in jax.devices()],
        "x64": bool(jax.config.jax_enable_x64),
    }
    return info


def block(x):
    import jax

    return jax.block_until_ready(x)


def _seconds(fn, args):
    """Wall seconds of one blocked call ``fn(*args)``."""
    t0 = time.perf_counter()
    block(fn(*args))
    return time.perf_counter() - t0


def timeit(fn, *args, repeats=5, first=True):
    """(first_call_seconds, min_seconds, median_seconds, runs) of ``fn(*args)`` (blocked);
    first_call_seconds is None with ``first=False`` (no separate first call)."""
    if first:
        return timeit_interleaved([fn], *args, repeats=repeats)[0]
    runs = [_seconds(fn, args) for _ in range(max(1, repeats))]
    return None, min(runs), statistics.median(runs), runs


def timeit_interleaved(fns, *args, repeats=5):
    """[(first_call_seconds, min_seconds, median_seconds, runs)] of each ``fn(*args)``, the
    repeats taken in turn (f1, f2, ..., f1, f2, ...) so that a drift in the machine's speed
    affects every function alike (their ratios are what is read)."""
    firsts = [_seconds(fn, args) for fn in fns]
    runs = [[] for _ in fns]
    for _ in range(max(1, repeats)):
        for fn, out in zip(fns, runs):
            out.append(_seconds(fn, args))
    return [(f, min(r), statistics.median(r), r) for f, r in zip(firsts, runs)]


def peak_rss_mib() -> float:
    """Peak resident set size of this process, MiB (ru_maxrss is KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--json", metavar="PATH", help="write the results as JSON to PATH")
    p.add_argument("--quick", action="store_true", help="smaller sizes, fewer repeats")
    return p


def finish(name: str, args, results, machine=None):
    """Print the machine record and write the JSON file if asked."""
    machine = machine or machine_info()
    print(f"# machine: {machine['cores']} cores, {machine['cpu_model']}, load "
          f"{machine['load_average_1min']:.2f}; python {machine['python']}, jax "
          f"{machine['jax']}, jaxlib {machine['jaxlib']}, numpy {machine['numpy']}; "
          f"{machine['date']}")
    if args.json:
        Path(args.json).write_text(json.dumps({"benchmark": name, "machine": machine,
                                               "results": results}, indent=2, default=float))
        print(f"# wrote {args.json}")


def table(rows, columns):
    """Print rows (dicts) as an aligned plain-text table."""
    cells = [[str(c) for c in columns]] + [[_fmt(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(columns))]
    for row in cells:
        print("  ".join(v.rjust(w) for v, w in zip(row, widths)))


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.4g}"
    return "" if v is None else str(v)


# --- scenarios and design parameters shared by the benchmarks ------------------------

GENERIC = "report-4.5"
MWIR = "exp25-mwir"

#: Preferred swept keys per scenario (the first five that exist are used).
PARAMS = {
    GENERIC: ["imager.display.magnification", "imager.h_pre.0.coef_mrad2",
              "imager.noise_psd_fL2_s_mrad2", "imager.display.luminance_fL", "target.contrast"],
    MWIR: ["imager.f_number", "imager.focal_length_cm", "imager.detector_um",
           "imager.dstar_cm_sqrtHz_per_W", "imager.optics_transmission",
           "imager.display.luminance_fL", "target.delta_t_K", "target.size_m"],
}

#: 32 ranges per scenario (the generic scenario's own 32; MWIR: 0.27-5.4 km).
RANGES_32 = {GENERIC: None, MWIR: (0.27, 5.4, 32)}


def ranges_32(name):
    import numpy as np

    spec = RANGES_32.get(name)
    return None if spec is None else np.linspace(*spec)


def available_scenarios(report=None):
    """The benchmark scenarios that load here; ``report`` (a dict) gets why others don't."""
    from ttpjax.scenarios import load_config

    out = []
    for name in (MWIR, GENERIC):
        try:
            load_config(name)
            out.append(name)
        except Exception as err:  # e.g. the thermal front end not registered yet
            if report is not None:
                report[name] = f"not available: {type(err).__name__}: {err}"
            print(f"# scenario {name}: not available ({err})")
    return out


def design_params(name, config, count=5):
    """Up to ``count`` numeric swept keys of a scenario: (paths, nominal values)."""
    from ttpjax.config_paths import get_value as _get

    out = []
    for path in PARAMS.get(name, []) + ["target.size_m", "target.contrast", "target.delta_t_K"]:
        try:
            v = _get(config, path)
        except Exception:
            continue
        if isinstance(v, (int, float)) and not isinstance(v, bool) and path not in out:
            out.append(path)
        if len(out) == count:
            break
    return out, [float(_get(config, p)) for p in out]


def design_batch(nominal, n, spread=0.2, seed=0):
    """n designs: each parameter uniform in nominal * [1 - spread, 1] (never above nominal,
    so a detector that fills its pitch or a transmission of 1 stays valid)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    nominal = np.asarray(nominal, float)
    return nominal * (1.0 - spread * rng.uniform(0.0, 1.0, size=(n, nominal.size)))


def np_pad_rows(theta, pad):
    """theta with its last row repeated ``pad`` times (how a sweep pads its last chunk)."""
    import numpy as np

    return np.concatenate([theta, np.repeat(theta[-1:], pad, axis=0)])
