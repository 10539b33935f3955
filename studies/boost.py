"""Optimal high-frequency boost, and what the TTP and Johnson metrics each predict (TR-230
Preface, Part 6, Appendices A and B).

TR-230's argument: the Johnson metric counts only the limiting frequency F_J where the
target contrast meets CTF_sys ("variations in CTF_sys below the cutoff frequency do not
affect the metric value", Part 6), so "the benefits of edge sharpening by high frequency
boost cannot be predicted" (Preface); the TTP metric integrates the excess contrast over
the whole band and does see them (Appendix B, Experiment 34: boost benefit "predicted
well"). Here both metrics are computed from the same CTF_sys, so the claim is tested, not
assumed. Boost: ``ttpjax.mtf.Boost`` (3-tap sharpening FIR, gain g at the half-sample
frequency) after detection in both directions, signal and noise alike, with the Section
4.4 peak normalisation. Two imagers:

* ``generic`` (the issue's "blurred, moderately noisy imager"): the report-4.5 chain with
  twice the pre-sample blur (exp(-0.07 xi^2)), V50 20; noise PSD = NOISE x report-4.5
  (argv[1], default 4). ``ttpjax.optimize`` (L-BFGS-B, 3 extra starts) finds the
  TTP-optimal gain; a scan over gain x noise factor (0 ... 256) maps where the two metrics
  agree and disagree.
* ``exp25`` (the report's own sampled MWIR imager, ``exp25-mwir``, ``imager.boost_gain``):
  undersampled (half-sample 3.67 cy/mrad), so F_J lies above the half-sample frequency,
  on the e-zoom/display MTF roll-off; scanned at D* = 1e11 (the scenario), 1e10, 3e9.

Johnson: TTPF A-5 (N_J - 1.6, N50 = 6.98, Appendix A), both with F_J free and with F_J
limited to the half-sample frequency (the Appendix A convention of Figure A5); TTP also
with and without that limit (Appendix A: "the TTP metric was not affected"). R50 = range
at P = 0.5, chance removed. Writes studies/results/boost.{md,json} and PNGs.
"""

import sys
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np

import ttpjax
from ttpjax import design
from ttpjax.performance import Task, range_at_probability
from ttpjax.scenarios import build, load_config

sys.path.insert(0, str(Path(__file__).parent))
from _common import active_bounds, md_table, peak, write_results  # noqa: E402

OUT = Path(__file__).parent / "results"
GAINS = np.linspace(1.0, 8.0, 57)
#: noise PSD factor over report-4.5 for the optimisation (argv[1])
NOISE = float(sys.argv[1]) if len(sys.argv) > 1 else 4.0
NOISE_SWEEP = [0.0, 1.0, 4.0, 16.0, 64.0, 256.0]
DSTAR_SWEEP = [1e11, 1e10, 3e9]
GAIN = "imager.h_post[1].gain"
PSD = "imager.noise_psd_fL2_s_mrad2"
SAME = design.Coupling("same boost V", "imager.v_post[1].gain", lambda get: get(GAIN), (GAIN,))
N50_JOHNSON = 6.98
METRICS = ("ttp", "ttp_halfsample", "johnson", "johnson_halfsample")
LABELS = {"ttp": "TTP", "ttp_halfsample": "TTP, band cut at half-sample",
          "johnson": "Johnson (F_J free)", "johnson_halfsample": "Johnson, F_J <= half-sample"}


def generic_config(noise=NOISE):
    cfg = load_config("report-4.5")
    boost = {"kind": "boost", "gain": 1.0, "pitch_mrad": cfg["imager"]["sample_pitch_h_mrad"]}
    for c in ("h_pre", "v_pre"):
        cfg = design.set_value(cfg, f"imager.{c}[0].coef_mrad2", 0.07)
    for c in ("h_post", "v_post"):
        cfg = design.set_value(cfg, f"imager.{c}", cfg["imager"][c] + [dict(boost)])
    return design.set_value(cfg, PSD, noise * design.get_value(cfg, PSD))


def exp25_config():
    return load_config("exp25-mwir")


def make_evaluator(cfg, gain_paths, knob_path, half_sample, batch=64):
    """ev(gains, knobs) -> array (n, 5): R50 (km) of the four METRICS and F_J at the
    Johnson R50 (cy/mrad), for paired 1-D arrays of gains and noise-knob values.

    ``gain_paths``: config paths set to the gain (H and V boost); ``knob_path``: the noise
    knob (PSD or D*). Compiled once (padded batches of ``batch``).
    """
    base = design.array_config(cfg)
    t_j = Task(N50_JOHNSON, "johnson", 0.0, False)

    def one(g, k):
        c = design.set_value(base, knob_path, k)
        for p in gain_paths:
            c = design.set_value(c, p, g)
        sc = build(c)
        t_ttp = Task(sc.task.v50, sc.task.ttpf, 0.0, False)
        kw = dict(atmosphere=sc.atmosphere, enhancement=sc.enhancement)
        hs = dict(band_limit_h=half_sample, band_limit_v=half_sample)
        r = [range_at_probability(sc.imager, sc.target, t_ttp, 0.5, **kw)[0],
             range_at_probability(sc.imager, sc.target, t_ttp, 0.5, **kw, **hs)[0],
             range_at_probability(sc.imager, sc.target, t_j, 0.5, **kw)[0],
             range_at_probability(sc.imager, sc.target, t_j, 0.5, **kw, **hs)[0]]
        perf = ttpjax.evaluate(sc.imager, sc.target, t_j, jnp.atleast_1d(r[2]), **kw)
        fj = perf.n_johnson[0] * r[2] / sc.target.size_m
        return jnp.stack(r + [fj])

    fn = design.batch_map(one, chunk_size=batch)

    def ev(gains, knobs):
        return fn(np.asarray(gains, float).ravel(), np.asarray(knobs, float).ravel())

    return ev


def metric_scan(ev, knobs):
    """{metric: (len(knobs), len(GAINS))} over the gain grid, plus "fj"."""
    gg, kk = np.meshgrid(GAINS, np.asarray(knobs, float), indexing="xy")
    out = ev(gg, kk).reshape(len(knobs), len(GAINS), 5)
    res = {m: out[..., i] for i, m in enumerate(METRICS)}
    res["fj"] = out[..., 4]
    return res


def summarise(ev, scan, knobs, knob_name, fine=17):
    """Per knob value: each metric's best gain (grid peak refined on a local fine grid)
    and its R50 change, and every metric's change at the TTP-best gain."""
    step = GAINS[1] - GAINS[0]
    local = {}
    gs, ks = [], []
    for i, k in enumerate(knobs):
        for m in METRICS:
            j = int(np.argmax(scan[m][i]))
            lg = np.linspace(max(GAINS[0], GAINS[j] - step), min(GAINS[-1], GAINS[j] + step),
                             fine)
            local[(i, m)] = lg
            gs.append(lg)
            ks.append(np.full(fine, k))
    vals = ev(np.concatenate(gs), np.concatenate(ks)).reshape(len(knobs), len(METRICS),
                                                              fine, 5)
    rows = []
    for i, k in enumerate(knobs):
        row = {knob_name: k}
        for a, m in enumerate(METRICS):
            r0 = float(scan[m][i][0])
            g_best, r_best = peak(local[(i, m)], vals[i, a, :, a])
            row[m] = {"r50_no_boost_km": r0, "best_gain": g_best, "r50_best_km": r_best,
                      "change_at_best_percent": 100 * (r_best / r0 - 1)}
        g_t, lg = row["ttp"]["best_gain"], local[(i, "ttp")]
        for a, m in enumerate(METRICS):
            r_t = float(np.interp(g_t, lg, vals[i, 0, :, a]))
            row[m]["change_at_ttp_best_gain_percent"] = 100 * (r_t / float(scan[m][i][0]) - 1)
        row["fj_no_boost_cy_mrad"] = float(scan["fj"][i][0])
        rows.append(row)
    return rows


def _chain_peak(sc, f=jnp.linspace(0.0, 30.0, 3001)):
    sysm = sc.imager.system()
    h = np.ones(f.shape)
    for c in tuple(sysm.h_pre) + tuple(sysm.h_post):
        h = h * np.abs(np.asarray(c(f)))
    return float(h.max())


def peak_gain(cfg_build, lo=1.0, hi=8.0, steps=30):
    """Gain at which the boosted chain's peak |Hsys| reaches 1 (the Section 4.4 kink), by
    bisection; None if it stays below 1 up to ``hi``."""
    if _chain_peak(cfg_build(hi)) <= 1.0:
        return None
    if _chain_peak(cfg_build(lo)) > 1.0:
        return lo
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _chain_peak(cfg_build(mid)) <= 1.0 else (lo, mid)
    return 0.5 * (lo + hi)


def noise_diagnostic(sc1, scg, freqs):
    """Per frequency: signal boost, change of the noise-to-signal and eye terms of CTF_sys
    and of CTF_sys itself between two built scenarios (no boost, boost)."""
    from ttpjax.ctf import ctf_sys, system_curves
    from ttpjax.grids import default_grid

    f = jnp.asarray(freqs, float)
    c1, cg = (system_curves(s.imager.system(), default_grid(), frequency=f) for s in (sc1, scg))
    b = np.abs(np.asarray(cg.mtf_h)) / np.abs(np.asarray(c1.mtf_h))
    q1 = np.asarray(c1.qh) * float(c1.qv_for_h)
    qg = np.asarray(cg.qh) * float(cg.qv_for_h)
    eye_noise_1 = np.asarray(c1.noise_h) * float(c1.gain) ** 2  # noise / eye term at g = 1
    fc = float(f[-1])
    edge = system_curves(sc1.imager.system(), default_grid(),
                         frequency=jnp.asarray([0.99 * fc, 1.01 * fc]))
    ce = np.asarray(ctf_sys(edge)[0])
    slope = float(np.log(ce[1] / ce[0]) / np.log(1.01 / 0.99))
    return {"frequency_cy_mrad": np.asarray(f), "signal_boost": b,
            "log_slope_ctf_sys_at_last": slope,
            "noise_to_signal_ratio": np.sqrt(qg / q1) / b,
            "eye_term_ratio": float(c1.gain) / (float(cg.gain) * b),
            "ctf_sys_ratio": np.asarray(ctf_sys(cg)[0]) / np.asarray(ctf_sys(c1)[0]),
            "noise_over_eye_term_no_boost": np.sqrt(eye_noise_1),
            "qv_ratio": float(cg.qv_for_h) / float(c1.qv_for_h)}


def main():
    t_start = time.perf_counter()
    OUT.mkdir(parents=True, exist_ok=True)
    # ---- generic: optimisation at the chosen noise level
    cfg = generic_config(NOISE)
    t0 = time.perf_counter()
    r = design.optimize(cfg, "range@0.5", [GAIN], solver="lbfgsb", bounds={GAIN: (1.0, 8.0)},
                     constraints=[SAME], multistart=3)
    t_opt = time.perf_counter() - t0
    r.report(OUT, "boost", ranges_km=np.linspace(0.5, 6, 40), start_config=cfg)
    psd0 = design.get_value(generic_config(1.0), PSD)
    hs_generic = 0.5 / cfg["imager"]["sample_pitch_h_mrad"]
    t0 = time.perf_counter()
    ev = make_evaluator(cfg, [GAIN, "imager.v_post[1].gain"], PSD, hs_generic)
    psds = [n * psd0 for n in NOISE_SWEEP]
    gen = metric_scan(ev, psds)
    gen_rows = summarise(ev, gen, psds, "noise_psd")
    for row, n in zip(gen_rows, NOISE_SWEEP):
        row["noise_factor"] = n
    t_gen = time.perf_counter() - t0
    # ---- exp25: the report's sampled imager
    e25 = exp25_config()
    pitch = 0.1 * e25["imager"]["pitch_um"] / e25["imager"]["focal_length_cm"]
    hs_e25 = 0.5 / pitch
    t0 = time.perf_counter()
    ev = make_evaluator(e25, ["imager.boost_gain"], "imager.dstar_cm_sqrtHz_per_W", hs_e25)
    ex = metric_scan(ev, DSTAR_SWEEP)
    ex_rows = summarise(ev, ex, DSTAR_SWEEP, "dstar")
    t_e25 = time.perf_counter() - t0

    def gen_at(g, noise=NOISE):
        c = design.set_value(generic_config(noise), GAIN, g)
        return build(design.set_value(c, "imager.v_post[1].gain", g))

    kink_gen = peak_gain(gen_at)
    kink_e25 = peak_gain(lambda g: build(design.set_value(e25, "imager.boost_gain", g)))
    # why the metrics part at high noise: CTF_sys terms with and without boost
    hi = max((r for r in gen_rows if r["ttp"]["change_at_best_percent"] <= 0.5
              and r["johnson"]["change_at_best_percent"] > 0.5),
             key=lambda r: r["noise_factor"], default=gen_rows[-1])
    g_d = hi["johnson"]["best_gain"]
    diag = noise_diagnostic(gen_at(1.0, hi["noise_factor"]), gen_at(g_d, hi["noise_factor"]),
                            [1.0, 2.0, 3.0, 4.0, hi["fj_no_boost_cy_mrad"]])
    diag.update({"noise_factor": hi["noise_factor"], "gain": g_d})
    total = time.perf_counter() - t_start
    i_n = NOISE_SWEEP.index(NOISE) if NOISE in NOISE_SWEEP else None
    opt_row = {"noise_factor": NOISE, "optimal_gain": r.optimal[GAIN],
               "r50_no_boost_km": r.value_initial, "r50_optimal_km": r.value_optimal,
               "change_percent": 100 * (r.value_optimal / r.value_initial - 1),
               "converged": r.converged, "iterations": r.iterations,
               "evaluations": r.evaluations, "grad_norm": r.grad_norm,
               "active_bounds": active_bounds(r), "spread": r.spread, "starts": r.starts,
               "search_seconds": t_opt}
    e0 = ex_rows[0]
    g_e = e0["ttp"]["best_gain"]
    diag_e = noise_diagnostic(
        build(design.set_value(e25, "imager.boost_gain", 1.0)),
        build(design.set_value(e25, "imager.boost_gain", g_e)),
        [1.0, 2.0, 3.0, hs_e25, e0["fj_no_boost_cy_mrad"]])
    diag_e.update({"dstar": e0["dstar"], "gain": g_e})
    data = {"generic": {"optimisation": opt_row, "half_sample_cy_mrad": hs_generic,
                        "ctf_terms_diagnostic": diag,
                        "gain_where_peak_mtf_exceeds_1": kink_gen, "summary": gen_rows,
                        "scan": {"gain": GAINS, "noise_factor": NOISE_SWEEP,
                                 "noise_psd_fL2_s_mrad2": psds,
                                 **{m: gen[m] for m in (*METRICS, "fj")}},
                        "scan_seconds": t_gen},
            "exp25": {"half_sample_cy_mrad": hs_e25, "gain_where_peak_mtf_exceeds_1": kink_e25,
                      "ctf_terms_diagnostic": diag_e,
                      "summary": ex_rows,
                      "scan": {"gain": GAINS, "dstar": DSTAR_SWEEP,
                               **{m: ex[m] for m in (*METRICS, "fj")}},
                      "scan_seconds": t_e25},
            "runtime_s": total}
    print({k: v for k, v in opt_row.items() if k != "starts"}, flush=True)
    plots(gen, ex, opt_row, i_n)
    write_results(OUT, "boost", markdown(data, i_n), data)


def _verdict(row):
    t = row["ttp"]["change_at_best_percent"]
    j = row["johnson"]["change_at_ttp_best_gain_percent"]
    jh = row["johnson_halfsample"]["change_at_ttp_best_gain_percent"]
    if t <= 0.5:
        jb = row["johnson"]
        return (f"TTP: boost gains < 0.5 %; Johnson {jb['change_at_best_percent']:+.1f} % at "
                f"g = {jb['best_gain']:.2f}")
    parts = [f"Johnson sees {j / t:.0%} of the TTP gain" if j > 0 else
             "Johnson predicts no gain or a loss"]
    if abs(jh - j) > 0.05:
        parts.append(f"{jh / t:.0%} with F_J cut at half-sample" if jh > 0.05 else
                     "none with F_J cut at half-sample")
    return "; ".join(parts)


def _table(rows, knob_name, knob_fmt):
    out = []
    for row in rows:
        t, j, jh, th = (row[m] for m in ("ttp", "johnson", "johnson_halfsample",
                                         "ttp_halfsample"))
        out.append([knob_fmt(row[knob_name]), t["r50_no_boost_km"], t["best_gain"],
                    t["change_at_best_percent"], th["change_at_ttp_best_gain_percent"],
                    j["r50_no_boost_km"], j["best_gain"], j["change_at_best_percent"],
                    j["change_at_ttp_best_gain_percent"],
                    jh["change_at_ttp_best_gain_percent"], row["fj_no_boost_cy_mrad"],
                    _verdict(row)])
    return md_table([knob_name, "TTP R50 g=1 (km)", "TTP best g", "TTP dR50 at best (%)",
                     "TTP band-cut dR50 at TTP best g (%)", "Johnson R50 g=1 (km)",
                     "Johnson best g", "Johnson dR50 at its best (%)",
                     "Johnson dR50 at TTP best g (%)", "Johnson F_J cut: dR50 at TTP best g (%)",
                     "F_J at Johnson R50, g=1 (cy/mrad)", "verdict"], out, fmt="{:.3g}")


def _stopper(g):
    o, kink = g["optimisation"], g["gain_where_peak_mtf_exceeds_1"]
    if kink is None or kink > o["optimal_gain"]:
        where = "never (up to g = 8)" if kink is None else f"only at g = {kink:.3f}"
        return (f"The boosted chain's peak reaches 1 {where}, above the optimum, and the "
                "optimum is smooth (zero gradient): the Section 4.4 normalisation does not set "
                "it, the noise the boost passes does (diagnostic in section 2).")
    return (f"The chain's peak reaches 1 at g = {kink:.3f}, below the optimum: beyond it the "
            "Section 4.4 normalisation (eye-contrast term) and the noise both limit the boost.")


def _fmt_g(v):
    return "never up to g = 8" if v is None else f"{v:.3f}"


def _e25_stopper(e):
    kink, g_t = e["gain_where_peak_mtf_exceeds_1"], e["summary"][0]["ttp"]["best_gain"]
    gs = [r["ttp"]["best_gain"] for r in e["summary"]]
    if kink is not None and kink <= g_t:
        return (f"The TTP optimum (g = {g_t:.2f}) lies just above the gain at which the chain "
                f"peaks at 1 (g = {kink:.3f}): beyond it the Section 4.4 normalisation charges "
                "the eye-contrast term, and TTP falls; here the normalisation, not the noise, "
                "stops the boost (TTP-best gain "
                f"{min(gs):.2f}-{max(gs):.2f} over D* {DSTAR_SWEEP[0]:.0e}-{DSTAR_SWEEP[-1]:.0e}).")
    return "The chain's peak stays below 1 up to the TTP optimum."


def _diag_table(d):
    rows = [[f, b, 100 * (ns - 1), 100 * (et - 1), 100 * (c - 1), r] for f, b, ns, et, c, r in zip(
        d["frequency_cy_mrad"], d["signal_boost"], d["noise_to_signal_ratio"],
        d["eye_term_ratio"], d["ctf_sys_ratio"], d["noise_over_eye_term_no_boost"])]
    return md_table(["xi (cy/mrad)", "signal boost |H_g|/|H_1|", "noise/signal term (%)",
                     "eye term (%)", "CTF_sys (%)", "noise / eye term at g = 1"], rows,
                    fmt="{:.3g}")


def _conclusion(g, e):
    e0 = e["summary"][0]
    t, gt = e0["ttp"]["change_at_best_percent"], e0["ttp"]["best_gain"]
    j = e0["johnson"]["change_at_ttp_best_gain_percent"]
    jh = e0["johnson_halfsample"]["change_at_ttp_best_gain_percent"]
    th = e0["ttp_halfsample"]["change_at_ttp_best_gain_percent"]
    holds = t > 1.0 and j < 0.25 * t
    s1 = (f"Exp 25 (D* {e0['dstar']:.0e}): TTP predicts {t:+.1f} % R50 at g = {gt:.2f} "
          f"({th:+.1f} % with the band cut at the half-sample frequency); Johnson predicts "
          f"{j:+.1f} % with F_J free and {jh:+.1f} % with F_J limited to the half-sample "
          f"frequency. ")
    if holds:
        s1 += ("Here the claim holds: F_J sits above the half-sample frequency where CTF_sys "
               "climbs steeply (d ln CTF_sys / d ln xi = "
               f"{e['ctf_terms_diagnostic']['log_slope_ctf_sys_at_last']:.1f}), so the boost "
               "barely moves it (and cannot "
               "move it at all once F_J is cut at the half-sample frequency, the Appendix A "
               "convention), while it lifts the contrast below the cutoff that TTP integrates: "
               "the Part 6 argument, 'variations in CTF_sys below the cutoff frequency do not "
               "affect the metric value'.")
    else:
        s1 += "Here the claim does not hold: Johnson sees a comparable share of the gain."
    same_sign, opposite = [], []
    for row in g["summary"]:
        tt = row["ttp"]["change_at_best_percent"]
        jj = row["johnson"]["change_at_best_percent"]
        jt = row["johnson"]["change_at_ttp_best_gain_percent"]
        n = f"x{row['noise_factor']:g}"
        if tt > 0.5 and jt > 0.25 * tt:
            same_sign.append(f"{n} (TTP {tt:+.1f} %, Johnson {jt:+.1f} % at the TTP gain)")
        elif tt <= 0.5 and jj > 0.5:
            opposite.append(f"{n} (TTP best {tt:+.1f} %, Johnson {jj:+.1f} % at "
                            f"g = {row['johnson']['best_gain']:.2f})")
    s2 = ("Generic Gaussian chain (F_J free to move, below the half-sample frequency, where "
          "the boost is large): ")
    if same_sign:
        s2 += ("Johnson also predicts a benefit at noise " + ", ".join(same_sign) +
               ", so the claim does not hold for this imager. ")
    if opposite:
        d = g["ctf_terms_diagnostic"]
        s2 += ("At noise " + ", ".join(opposite) + " the metrics disagree the other way: TTP "
               "predicts that boost does not pay, Johnson that it still helps. The diagnostic "
               f"table shows why: at {d['frequency_cy_mrad'][0]:g} cy/mrad the boost lifts the "
               f"signal by {100 * (d['signal_boost'][0] - 1):.0f} % but the noise-to-signal "
               f"term by {100 * (d['noise_to_signal_ratio'][0] - 1):+.0f} % (QV x"
               f"{d['qv_ratio']:.2f}: the horizontal CTF's noise term carries the vertical "
               "noise bandwidth, which the vertical boost raises at every frequency, and QH "
               "collects the more strongly boosted noise above xi in the octave-wide eye "
               "filter), so CTF_sys rises where TTP collects most of its value, while at the "
               f"cutoff ({d['frequency_cy_mrad'][-1]:.2f} cy/mrad) the eye term falls by "
               f"{-100 * (d['eye_term_ratio'][-1] - 1):.0f} % and CTF_sys changes by "
               f"{100 * (d['ctf_sys_ratio'][-1] - 1):+.0f} %. The single-frequency Johnson "
               "metric does not weigh the mid-band loss: the report's other criticism of "
               "Johnson (Rosell: it mispredicts noise), not a missed boost benefit.")
        if d["ctf_sys_ratio"][-1] < 1.0:
            s2 += (" The issue's expectation, that in a noise-limited case the boost raises the "
                   "noise at the cutoff so that F_J stays or falls, is not what this model does "
                   "for this imager: CTF_sys at the cutoff falls, so F_J moves up.")
    return (s1 + "\n\n" + s2 + "\n\nSo the claim is regime-dependent: it holds where the "
            "Johnson cutoff is pinned (undersampled imagers, a hard band or MTF limit) and "
            "not where a smooth MTF lets the cutoff follow the boost.")


def markdown(data, i_n):
    g, e = data["generic"], data["exp25"]
    de = e["ctf_terms_diagnostic"]
    kink_g = _fmt_g(g["gain_where_peak_mtf_exceeds_1"])
    o = g["optimisation"]
    j_at = (g["summary"][i_n]["johnson"]["change_at_ttp_best_gain_percent"]
            if i_n is not None else float("nan"))
    e0 = e["summary"][0]
    r50s = (f"{o['r50_no_boost_km']:.4f} / {o['r50_optimal_km']:.4f} "
            f"({o['change_percent']:+.2f} %)")
    sp = o["spread"]
    starts = (f"{sp['n']} starts, best {sp['max']:.6g}, worst {sp['min']:.6g} km, "
              f"{sp['converged']} converged" if sp else "single start")
    return f"""# High-frequency boost: optimum gain, and TTP versus Johnson

Boost: `ttpjax.mtf.Boost` (3-tap FIR, gain g at the half-sample frequency; the report gives
no formula, docs/model.md section 8), after detection in both directions, signal and noise
alike, Section 4.4 peak normalisation (the display modulation cannot exceed 1, so once the
boosted chain peaks above 1 the eye-contrast term pays). R50 = range at P = 0.5, chance
removed. Johnson: TTPF A-5 (N_J - 1.6, N50 = {N50_JOHNSON}), from the same CTF_sys as TTP;
absolute R50s of the two metrics differ (different calibrations), so compare changes.

## 1. Optimum gain: blurred, moderately noisy generic imager

report-4.5 chain with pre-sample blur exp(-0.07 xi^2) (twice the report's), noise PSD
{o['noise_factor']:g} x report-4.5, V50 20, sample pitch 1/15 mrad (half-sample
{g['half_sample_cy_mrad']:.2f} cy/mrad). Free: the boost gain g in [1, 8] (H and V coupled).
Objective: maximise TTP R50. Solver: `ttpjax.optimize`, L-BFGS-B, start g = 1 plus
3 random starts.

| quantity | value |
|---|---|
| optimal gain | {o['optimal_gain']:.3f} |
| R50 at g = 1 / at optimum (km) | {r50s} |
| iterations / evaluations / converged | {o['iterations']} / {o['evaluations']} / {o['converged']} |
| multistart | {starts} |
| active bounds | {'; '.join(o['active_bounds']) or 'none (interior optimum)'} |
| gain at which the boosted chain's peak reaches 1 (Section 4.4) | {kink_g} |
| Johnson R50 change at the TTP optimum | {j_at:+.2f} % |

{_stopper(g)}

## 2. TTP versus Johnson over noise (generic imager)

Scan over g = 1 ... 8 (step {GAINS[1] - GAINS[0]:.3g}) for noise factors {NOISE_SWEEP}; best
gains refined by a parabola on the scan.

{_table(g['summary'], 'noise_factor', lambda v: f'{v:g}')}

Why the metrics part (noise x{g['ctf_terms_diagnostic']['noise_factor']:g}, g = 1 ->
{g['ctf_terms_diagnostic']['gain']:.2f}, the Johnson-best gain): change of each CTF_sys term
(horizontal; the last row is F_J at the Johnson R50 without boost). The vertical noise
bandwidth QV of the horizontal CTF grows by x{g['ctf_terms_diagnostic']['qv_ratio']:.2f}.

{_diag_table(g['ctf_terms_diagnostic'])}

## 3. The report's sampled imager (Exp 25 MWIR, `imager.boost_gain`)

Undersampled: half-sample {e['half_sample_cy_mrad']:.2f} cy/mrad while F_J (no boost) is
{e0['fj_no_boost_cy_mrad']:.2f} cy/mrad, above it, where the detector and post-sample (e-zoom,
display) MTFs roll off. The chain's peak reaches 1 at g =
{_fmt_g(e['gain_where_peak_mtf_exceeds_1'])}. Scan over g = 1 ... 8 at three D*.

{_table(e['summary'], 'dstar', lambda v: f'{v:.0e}')}

{_e25_stopper(e)}

CTF_sys terms, g = 1 -> {de['gain']:.2f} (D* {de['dstar']:.0e}; rows: 1, 2, 3 cy/mrad,
the half-sample frequency, F_J without boost):

{_diag_table(de)}

At F_J, d ln CTF_sys / d ln xi = {de['log_slope_ctf_sys_at_last']:.1f}: a
{100 * (de['ctf_sys_ratio'][-1] - 1):+.0f} % change of CTF_sys there moves F_J by only about
{-100 * np.log(de['ctf_sys_ratio'][-1]) / de['log_slope_ctf_sys_at_last']:+.1f} %, while the
drop of CTF_sys at 1-3 cy/mrad raises the TTP integrand over most of the band.

## Conclusion

{_conclusion(g, e)}

Runtime {data['runtime_s']:.0f} s (search {o['search_seconds']:.0f} s, generic scan
{g['scan_seconds']:.0f} s, Exp 25 scan {e['scan_seconds']:.0f} s, compiles included) on
the shared 2-core machine.
"""


def plots(gen, ex, opt_row, i_n):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    for i, n in enumerate(NOISE_SWEEP):
        (ln,) = ax.plot(GAINS, gen["ttp"][i] / gen["ttp"][i][0], label=f"TTP, noise x{n:g}")
        ax.plot(GAINS, gen["johnson"][i] / gen["johnson"][i][0], "--", color=ln.get_color())
    ax.axvline(opt_row["optimal_gain"], color="k", ls=":",
               label=f"TTP optimum g = {opt_row['optimal_gain']:.2f} (noise x{NOISE:g})")
    ax.set_title("generic blurred imager (solid TTP, dashed Johnson)")
    ax.set_xlabel("boost gain at the half-sample frequency")
    ax.set_ylabel("R50 / R50(g = 1)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax = axes[1]
    styles = {"ttp": "-", "ttp_halfsample": "-.", "johnson": "--", "johnson_halfsample": ":"}
    for i, d in enumerate(DSTAR_SWEEP):
        color = f"C{i}"
        for m, ls in styles.items():
            ax.plot(GAINS, ex[m][i] / ex[m][i][0], ls, color=color,
                    label=f"{LABELS[m]}, D* {d:.0e}" if i == 0 or m == "ttp" else None)
    ax.set_title("Exp 25 sampled MWIR")
    ax.set_xlabel("boost gain at the half-sample frequency")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "boost.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
