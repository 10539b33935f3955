"""Fixtures of the design-layer tests."""

import pytest

import ttpjax.design.search as search
from ttpjax.design.search import _common, _host_model


@pytest.fixture
def toy_search(monkeypatch, request):
    """The design search with its model replaced by a toy, R = focal length / 22 cm (the
    search loop is real, the model is not compiled): returns the lists that each trace of
    the toy model and of the search loop (``_run_one``) appends to. The host model's
    executables of the toy are dropped afterwards."""
    model_traces, loop_traces = [], []

    def toy_objective(cfg, objective, grid):
        model_traces.append(1)
        return cfg["imager"]["focal_length_cm"] / 22.0

    run_one = search._run_one

    def counted_run_one(*a, **k):
        loop_traces.append(1)
        return run_one(*a, **k)

    monkeypatch.setattr(_common, "design_scenario", lambda cfg, spec: cfg)
    monkeypatch.setattr(_common, "objective_value", toy_objective)
    monkeypatch.setattr(search, "_run_one", counted_run_one)
    _host_model.executable.cache_clear()
    request.addfinalizer(_host_model.executable.cache_clear)
    return model_traces, loop_traces
