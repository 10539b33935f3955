"""Study: direct-view Gen III image-intensifier goggle (TR-230 Section 8.2), P versus range.

Scenario ``i2-goggle-starlight`` (ASSUMED ANVIS-like goggle, ILLUSTRATIVE spectra) under
overcast starlight, clear starlight and quarter moon (the one-key switch
``imager.illumination``), plus a noise-factor-1.4 (ideal MCP) tube at starlight. Writes
studies/results/i2_goggle.{png,md,json}. Run: ``.venv/bin/python studies/i2_goggle.py``.
"""

from __future__ import annotations

import pathlib

from _common import variant_study

NAME = "i2_goggle"
SCENARIO = "i2-goggle-starlight"
VARIANTS = {
    "overcast starlight (1e-5 fc)": ['imager.illumination="overcast-starlight"'],
    "starlight (1e-4 fc)": [],
    "starlight, Nf = 1.4": ["imager.noise_factor=1.4"],
    "quarter moon (1e-3 fc)": ['imager.illumination="quarter-moon"'],
}
OUT = pathlib.Path(__file__).resolve().parent / "results"


def details(cam):
    e = cam.noise()
    b = cam.brightness()
    return {
        "eav_e_per_s_mrad2": float(e["eav"]),
        "noise_density_s_mrad2": float(e["density"]),
        "ebi_modulation": float(e["ebi_modulation"]),
        "responsivity_uA_lm": float(e["resp"]),
        "eyepiece_luminance_fL": float(b["bout_fL"]),
        "unlimited_luminance_fL": float(b["bout_unlimited_fL"]),
    }


TABLE = dict(
    title="Gen III I2 goggle (TR-230 Sec 8.2), 3 m target",
    intro=["Section 8.2 direct-view I2 (ttpjax.imagers.intensifier.DirectViewI2, Eq 8.23); "
           "spectra", "are ILLUSTRATIVE presets (ttpjax.spectra); the goggle is an assumed "
           "ANVIS-like design."],
    columns=[("Eav (e/s/mrad^2)", "eav_e_per_s_mrad2", "{:.3e}"),
             ("density (s mrad^2)", "noise_density_s_mrad2", "{:.3e}"),
             ("Eav/Enoise", "ebi_modulation", "{:.4f}"),
             ("eyepiece fL", "eyepiece_luminance_fL", "{:.3g}")],
)

if __name__ == "__main__":
    variant_study(OUT, NAME, SCENARIO, VARIANTS, details, **TABLE)
