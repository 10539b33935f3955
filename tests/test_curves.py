"""CTF_sys at a range: a range-independent design's curves come from evaluate's specialised
System, and equal those traced from its whole System."""

import numpy as np
import pytest

from ttpjax import scenarios
from ttpjax.curves import _ctf_at_range, ctf_at_range
from ttpjax.grids import default_grid
from ttpjax.performance import arrayify


@pytest.mark.parametrize("name", ["exp25-mwir", "report-4.5"])
def test_specialised_curves_equal_the_whole_systems(name):
    sc = scenarios.build(scenarios.load_config(name))
    r = float(np.asarray(sc.range_km)[3])
    got = ctf_at_range(sc.imager, sc.target, r, atmosphere=sc.atmosphere,
                       enhancement=sc.enhancement)
    want = _ctf_at_range(arrayify(sc.imager), arrayify(sc.target), np.float64(r),
                         sc.atmosphere, sc.enhancement, default_grid())
    for a, b in ((got.ctf_sys_h, want.ctf_sys_h), (got.ctf_sys_v, want.ctf_sys_v),
                 (got.curves.ctf_eye, want.curves.ctf_eye),
                 (got.curves.frequency, want.curves.frequency)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(float(got.contrast), float(want.contrast), rtol=1e-14)
