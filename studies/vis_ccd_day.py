"""Study: daytime visible CCD camera (TR-230 Section 8.1), P versus range.

Scenario ``vis-ccd-day`` (ttpjax/scenarios/vis-ccd-day.toml: ASSUMED 640x480 CCD, 100 mm
F/5.6, ILLUSTRATIVE spectra) and three variants: dusk light (1 fc, noise matters), the
display contrast held at 50 % (Eq 8.45), and electronic interlace. Writes
studies/results/vis_ccd_day.{png,md,json}. Run: ``.venv/bin/python studies/vis_ccd_day.py``.
"""

from __future__ import annotations

import pathlib

from _common import variant_study

NAME = "vis_ccd_day"
SCENARIO = "vis-ccd-day"
VARIANTS = {
    "baseline (1000 fc, SGR 3)": [],
    "dusk (1 fc)": ["imager.illuminance_fc=1.0"],
    "display contrast 0.5 (Eq 8.45)": ['enhancement.mode="display"',
                                       "enhancement.display_contrast=0.5"],
    "electronic interlace": ['imager.interlace="electronic"'],
}
OUT = pathlib.Path(__file__).resolve().parent / "results"


def details(cam):
    e = cam.electrons()
    return {
        "eav_e_per_s_mrad2": float(e["eav"]),
        "noise_density_s_mrad2": float(e["density"]),
        "signal_e_per_pixel_per_frame": float(e["eav"]) * float(
            cam.pitch_h_mrad * cam.pitch_v_mrad) / float(cam.frame_rate_hz),
        "magnification": float(cam.system().magnification),
    }


TABLE = dict(
    title="Daytime silicon CCD (TR-230 Sec 8.1), 3 m target",
    intro=["Section 8.1 staring FPA (ttpjax.imagers.reflective.ReflectiveCamera); spectra are",
           "ILLUSTRATIVE presets (ttpjax.spectra); the camera is an assumed 640x480 CCD."],
    columns=[("Eav (e/s/mrad^2)", "eav_e_per_s_mrad2", "{:.3e}"),
             ("density (s mrad^2)", "noise_density_s_mrad2", "{:.3e}"),
             ("e/pixel/frame", "signal_e_per_pixel_per_frame", "{:.3g}")],
)

if __name__ == "__main__":
    variant_study(OUT, NAME, SCENARIO, VARIANTS, details, **TABLE)
