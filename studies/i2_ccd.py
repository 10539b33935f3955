"""Study: image intensifier fiber-coupled to a CCD (TR-230 Section 8.3), P versus range.

Scenario ``i2-ccd`` (ASSUMED 100 mm F/1.5, 2:1 taper, 640x480 CCD, display contrast held at
25 %, ILLUSTRATIVE spectra) at quarter moon and starlight, with the CCD read noise at 50 and
5 electrons (the second noise source of Eqs 8.34/8.39), and the display contrast at 10 %.
Writes studies/results/i2_ccd.{png,md,json}. Run: ``.venv/bin/python studies/i2_ccd.py``.
"""

from __future__ import annotations

import pathlib

from _common import variant_study

NAME = "i2_ccd"
SCENARIO = "i2-ccd"
VARIANTS = {
    "quarter moon, 50 e read noise": [],
    "quarter moon, 5 e read noise": ["imager.read_noise_electrons=5.0"],
    "starlight, 50 e read noise": ['imager.illumination="starlight"'],
    "starlight, 5 e read noise": ['imager.illumination="starlight"',
                                  "imager.read_noise_electrons=5.0"],
    "quarter moon, display contrast 0.1": ["enhancement.display_contrast=0.1"],
}
OUT = pathlib.Path(__file__).resolve().parent / "results"


def details(cam):
    sys = cam.system()
    n = cam.ccd_noise()
    return {
        "eav_e_per_s_mrad2": float(cam.cathode_electrons()["eav"]),
        "tube_noise_density_s_mrad2": float(sys.noise[0].density),
        "ccd_noise_density_s_mrad2": float(sys.noise[1].density),
        "ccd_gain_e_per_cathode_e": float(n["ccd_gain"]),
        "ccd_electrons_per_field": float(n["ccd_electrons_per_field"]),
        "phosphor_fL": float(n["bphos_fL"]),
        "magnification": float(sys.magnification),
    }


TABLE = dict(
    title="Gen III I2 + CCD (TR-230 Sec 8.3), 3 m target",
    intro=["Section 8.3 I2 coupled to a CCD (ttpjax.imagers.intensifier.I2CCDCamera, Eqs "
           "8.27-8.39,", "two noise sources); ILLUSTRATIVE spectra; densities in s mrad^2 "
           "(over Eav^2)."],
    columns=[("Eav (e/s/mrad^2)", "eav_e_per_s_mrad2", "{:.3e}"),
             ("tube density", "tube_noise_density_s_mrad2", "{:.3e}"),
             ("CCD density", "ccd_noise_density_s_mrad2", "{:.3e}"),
             ("CCD e per cathode e", "ccd_gain_e_per_cathode_e", "{:.3g}"),
             ("CCD e/pixel/field", "ccd_electrons_per_field", "{:.3g}")],
)

if __name__ == "__main__":
    variant_study(OUT, NAME, SCENARIO, VARIANTS, details, **TABLE)
