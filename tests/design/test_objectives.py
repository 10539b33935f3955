"""Design objectives (ttpjax.design.objectives): the grammar, band-limited terms against
``ttpjax.evaluate`` and ``range_at_probability``, and the errors of terms an imager cannot
take."""

import re

import jax.numpy as jnp
import numpy as np
import pytest

import ttpjax
from ttpjax import design
from ttpjax.config_paths import set_value
from ttpjax.params import ParameterError
from ttpjax.performance import range_at_probability
from ttpjax.scenarios import build, load_config

PITCH_H = "imager.sample_pitch_h_mrad"


@pytest.fixture(scope="module")
def r45():
    return load_config("report-4.5")


def test_parse_objective():
    o = design.parse_objective("probability@2.0")
    assert o.terms == (design.Term("probability", 2.0),)
    assert design.parse_objective("range@0.5").unit == "km"
    m = design.parse_objective("mean-probability@1:3").terms[0]
    assert (m.kind, m.a, m.b) == ("mean-probability", 1.0, 3.0)
    w = design.parse_objective("0.2*range@0.5[detect] + 0.8*range@0.5[identify]")
    assert [t.weight for t in w.terms] == [0.2, 0.8]
    assert [t.task for t in w.terms] == ["detect-medium-clutter", "identify-12-target"]
    assert design.parse_objective("probability@1.5e0[v50=20]").terms[0].task == "v50=20"
    for bad in ("range@1.5", "mean-probability@3:1", "speed@2", "probability@2[nothing]", ""):
        with pytest.raises(ValueError):
            design.parse_objective(bad)


def test_parse_objective_band_limit():
    """A term may carry a TTP band limit: band<=F (cy/mrad) or band<=half-sample, alone or
    after the task; labels parse back to the same terms."""
    (t,) = design.parse_objective("range@0.5[band<=half-sample]").terms
    assert (t.kind, t.task, t.band) == ("range", None, design.HALF_SAMPLE)
    obj = design.parse_objective(
        "0.3*probability@2[identify, band<=3.5] + 0.7*mean-probability@1:3[band <= 2e0]")
    assert [(t.task, t.band) for t in obj.terms] == [("identify-12-target", 3.5), (None, 2.0)]
    assert obj.text == ("0.3*probability@2[identify-12-target, band<=3.5] + "
                        "0.7*mean-probability@1:3[band<=2]")
    assert design.parse_objective(obj.text) == obj
    assert design.parse_objective("range@0.5").terms[0].band is None
    cases = {"range@0.5[band<=0]": "F > 0", "range@0.5[band<=fast]": "band<=half-sample",
             "range@0.5[band=3]": "write the band limit as band<=F",
             "range@0.5[identify, detect]": "more than one task",
             "range@0.5[band<=1, band<=2]": "more than one band limit",
             "range@0.5[band<=3, nothing]": "'nothing' is not a Table 6.2 preset"}
    for text, needle in cases.items():
        with pytest.raises(ValueError, match=re.escape(needle)):
            design.parse_objective(text)


@pytest.mark.slow
def test_band_limited_terms_match_evaluate(r45):
    """``band<=half-sample`` cuts the TTP bands at 0.5 / sample pitch (H and V each), as
    ``ttpjax.evaluate(band_limit_h, band_limit_v)``; a number cuts both at that frequency;
    the cut follows a free sample pitch, with an exact gradient."""
    cfg = set_value(r45, PITCH_H, 0.3)  # half-sample 1.67 cy/mrad: inside the band
    sc = build(cfg)
    hs_h, hs_v = 0.5 / 0.3, 0.5 / cfg["imager"]["sample_pitch_v_mrad"]
    kw = dict(atmosphere=sc.atmosphere, enhancement=sc.enhancement)

    def p_at_2km(**limits):
        return float(ttpjax.evaluate(sc.imager, sc.target, sc.task, jnp.array([2.0]), **kw,
                                     **limits).probability[0])

    free, cut = p_at_2km(), p_at_2km(band_limit_h=hs_h, band_limit_v=hs_v)
    assert cut < free - 0.01
    value = design.objective_value
    assert float(value(sc, "probability@2")) == pytest.approx(free, rel=1e-12)
    assert float(value(sc, "probability@2[band<=half-sample]")) == pytest.approx(cut, rel=1e-12)
    assert float(value(sc, "probability@2[band<=1000]")) == pytest.approx(free, rel=1e-12)
    assert float(value(sc, "probability@2[band<=1.2]")) < cut
    r_cut, ok = range_at_probability(sc.imager, sc.target, sc.task, 0.5, **kw,
                                     band_limit_h=hs_h, band_limit_v=hs_v)
    assert bool(ok)
    assert float(value(sc, "range@0.5[band<=half-sample]")) == pytest.approx(float(r_cut),
                                                                              rel=1e-10)
    prob = design.Problem(cfg, "probability@2[band<=half-sample]", [PITCH_H],
                          bounds={PITCH_H: (0.2, 0.45)})
    v, g = prob.value_and_grad()
    assert v == pytest.approx(cut, rel=1e-12)
    h = 1e-6
    fd = (prob.value([0.3 + h]) - prob.value([0.3 - h])) / (2 * h)
    assert np.isfinite(g[0]) and g[0] == pytest.approx(fd, rel=1e-4)
    # and through R(P = 0.5): the band limit is part of the implicit derivative's model
    prob = design.Problem(cfg, "range@0.5[band<=half-sample]", [PITCH_H],
                          bounds={PITCH_H: (0.2, 0.45)})
    v, g = prob.value_and_grad()
    assert v == pytest.approx(float(r_cut), rel=1e-10)
    fd = (prob.value([0.3 + h]) - prob.value([0.3 - h])) / (2 * h)
    assert np.isfinite(g[0]) and g[0] == pytest.approx(fd, rel=1e-4)


def test_half_sample_band_needs_one_sample_pitch(r45):
    """An unsampled or range-dependent imager has no half-sample frequency: a clear error
    when the problem is set up, not inside a trace; the reference path has no band limit."""
    with pytest.raises(ParameterError, match="not sampled"):
        design.Problem(load_config("i2-goggle-starlight"), "range@0.5[band<=half-sample]",
                       ["target.size_m"])
    with pytest.raises(ParameterError, match="range dependent"):
        design.Problem(load_config("lrg-speckle"), "probability@1[band<=half-sample]",
                       ["target.size_m"])
    with pytest.raises(ParameterError, match="has a band limit"):
        design.reference_objective(r45, "range@0.5[band<=3]")
