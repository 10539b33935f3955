"""CTF_sys at a range: a range-independent design's curves come from evaluate's specialised
System, and equal those traced from its whole System; the MTF budget is each component's
MTF as it evaluates on its own."""

import numpy as np
import pytest

from ttpjax import scenarios
from ttpjax.curves import _ctf_at_range, component_name, ctf_at_range, mtf_budget, system_at
from ttpjax.eye import observer_mtf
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


@pytest.mark.parametrize("direction", ["h", "v"])
def test_mtf_budget_is_each_component_at_the_frequencies(direction):
    """Each entry is that component's MTF evaluated on its own, in chain order; the eye's at
    f / SMAG; the last the product of all of them."""
    sc = scenarios.build(scenarios.load_config("exp25-mwir"))
    f = np.linspace(0.0, 12.0, 25)
    budget = mtf_budget(sc.imager, 2.0, f, direction=direction)
    system = system_at(sc.imager, 2.0)
    chains = (system.h_pre, system.h_post) if direction == "h" else (system.v_pre,
                                                                      system.v_post)
    comps = [(where, c) for where, chain in zip(("pre", "post"), chains) for c in chain]
    labels = list(budget)
    assert len(labels) == len(comps) + 2
    total = np.ones_like(f)
    for label, (where, comp) in zip(labels, comps):
        assert label.rstrip("'") == f"{where}: {component_name(comp)}"
        want = np.broadcast_to(np.asarray(comp(f), float), f.shape)
        np.testing.assert_allclose(budget[label], want, rtol=1e-14, atol=1e-15)
        total = total * want
    eye = np.asarray(observer_mtf(system.observer, f / float(system.magnification),
                                  float(system.luminance_fL)))
    np.testing.assert_allclose(budget["eye (at f / SMAG)"], eye, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(budget["system x eye"], total * eye, rtol=1e-13, atol=1e-15)
