"""Uncertainty bands on P(R) and on the range at a probability.

    res = ttpjax.uncertainty("report-4.5", 10_000, inputs={
        "v50": {"dist": "lognormal", "sigma": 0.2},
        "size_m": {"dist": "normal", "rel_sd": 0.05}})
    res.probability_percentiles   # [percentile, range]: Monte Carlo
    res.delta_percentiles         # the same from the first-order (delta-method) band
    res.range_percentiles         # [percentile, probability]: R at P = 0.5...

The uncertain inputs and their laws come from the scenario's ``[uncertainty]`` section
(:mod:`ttpjax.scenarios.uncertainty`: V50, target size, contrast or Delta T, extinction;
normal, lognormal or uniform, truncated to each input's domain) or from ``inputs``, a
section given in Python. Two estimates are computed side by side:

* **Monte Carlo.** ``n_samples`` draws of the inputs (independent, from the quantile
  function of each truncated law at uniform variates of ``jax.random`` with the ``seed``:
  the same seed gives the same numbers) are evaluated by one vmapped, compiled model,
  chunk by chunk (:func:`ttpjax._batching.map_chunks`): P at the scenario's ranges and the
  range at each probability (:func:`ttpjax.range_at_probability`, 0.01-100 km). The
  percentiles of the samples are the band. It assumes only that the inputs are
  independent and follow their laws; its error falls as 1/sqrt(n_samples).
* **Delta method.** The exact derivatives of P(R) and of R(p) with respect to the inputs
  at the scenario's values give sigma^2 = sum_i (dP/dtheta_i)^2 var(theta_i) (var: each
  truncated law's variance), and the band P0 + z_q sigma (z_q the standard normal quantile
  of each percentile; P clipped to [0, 1]). Both come from one forward-mode Jacobian
  (``jax.jacfwd``) of P(theta, R), not through the range solve: at the scenario's ranges
  and at R*_p, the range at each p of the scenario's values (from the Monte Carlo model's
  first row), with one more column for dP/dR there. R*(theta) is defined by
  P(R*, theta) = p, so the implicit-function theorem gives dR*/dtheta = -(dP/dtheta) /
  (dP/dR) at R*; 0 where p is not reached in 0.01-100 km (the end is returned, whatever the
  inputs) or where dP/dR = 0. It assumes P is linear in the
  inputs over their spread and the result normal: where it matches the Monte Carlo band,
  the linear band is enough.

The inputs are set into the scenario config at their config paths with
:func:`ttpjax.design.parameters.set_free_value` (the path grammar of ``--set`` and the
design parameters) and the model rebuilt from it, so the samples change only the target,
task and atmosphere leaves; the imager's curves and band preparation do not depend on
them and are computed once per compiled chunk.

Units: ranges in km, probabilities chance removed (Eq 6.6), inputs in their keys' units.
The module is callable: ``ttpjax.uncertainty(...)`` is :func:`uncertainty`.
"""

from __future__ import annotations

import functools
import json
import statistics
import sys
import types
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from ._batching import map_chunks
from .config_paths import get_value
from .design.parameters import set_free_value
from .params import ParameterError
from .performance import evaluate
from .scenarios import build, load_config, validate_config
from .scenarios.uncertainty import input_distributions, nominal_config
from .sweep import DEFAULT_CHUNK

__all__ = ["MAX_SAMPLES", "UncertaintyResult", "uncertainty"]

#: The most samples one call takes.
MAX_SAMPLES = 10_000_000
#: Samples per compiled call (the last chunk is padded): the sweep's chunk, where a 2-core
#: CPU runs at its lowest time per sample (:data:`ttpjax.sweep.DEFAULT_CHUNK`).
CHUNK = DEFAULT_CHUNK


@dataclass(frozen=True)
class UncertaintyResult:
    """Monte Carlo and delta-method bands of one scenario (see the module docstring).

    Shapes: ``n`` samples, ``k`` inputs, ``q`` percentiles, ``m`` ranges, ``j``
    probabilities. Ranges in km, probabilities chance removed (Eq 6.6).

    Attributes:
        scenario: the scenario's name.
        n_samples, seed: the Monte Carlo sample count and the seed of its draws.
        inputs: ``{config path: Distribution}``, the laws sampled (truncated to each
            input's domain; ``Distribution.truncated`` is the probability cut off).
        percentiles: [q] the percentiles of every band, in (0, 100).
        probabilities: [j] the probabilities whose ranges are solved for.
        range_km: [m] the scenario's ranges.
        probability: [m] P at the scenario's values.
        probability_mean, probability_sd: [m] the Monte Carlo mean and standard deviation.
        probability_percentiles: [q, m] the Monte Carlo percentiles of P.
        delta_sd: [m] the delta method's sigma of P (None without ``delta_method``).
        delta_percentiles: [q, m] P + z_q sigma, clipped to [0, 1] (or None).
        range_at_probability: [j] R(p) at the scenario's values, km.
        range_bracketed: [j] whether 0.01-100 km brackets it.
        range_percentiles: [q, j] the Monte Carlo percentiles of R(p), km; a sample whose
            P does not cross p in 0.01-100 km counts at the nearer end.
        range_bracketed_fraction: [j] the fraction of samples whose R(p) is bracketed.
        range_delta_sd: [j] the delta method's sigma of R(p), km (or None).
        range_delta_percentiles: [q, j] R(p) + z_q sigma, km (or None).
        gradient_probability: [m, k] dP/dtheta at the scenario's values (or None).
        gradient_range: [j, k] dR(p)/dtheta, km per input unit (or None).
        samples: [n, k] the input samples, columns in the order of ``inputs``.
        probability_samples: [n, m] P of each sample.
        range_samples: [n, j] R(p) of each sample, km.
    """

    scenario: str
    n_samples: int
    seed: int
    inputs: dict
    percentiles: np.ndarray
    probabilities: np.ndarray
    range_km: np.ndarray
    probability: np.ndarray
    probability_mean: np.ndarray
    probability_sd: np.ndarray
    probability_percentiles: np.ndarray
    delta_sd: np.ndarray | None
    delta_percentiles: np.ndarray | None
    range_at_probability: np.ndarray
    range_bracketed: np.ndarray
    range_percentiles: np.ndarray
    range_bracketed_fraction: np.ndarray
    range_delta_sd: np.ndarray | None
    range_delta_percentiles: np.ndarray | None
    gradient_probability: np.ndarray | None
    gradient_range: np.ndarray | None
    samples: np.ndarray
    probability_samples: np.ndarray
    range_samples: np.ndarray


def _scenario(cfg, paths, theta):
    """The scenario of ``cfg`` with the inputs at ``paths`` set to theta [k]."""
    for i, path in enumerate(paths):
        cfg = set_free_value(cfg, path, theta[i])
    return build(cfg)


def _model(cfg, paths, range_km, probabilities):
    """theta [k] -> (P [m], R(p) [j], bracketed [j]) of ``cfg`` with the inputs at theta."""
    ranges = jnp.asarray(range_km)
    probs = jnp.asarray(probabilities) if len(probabilities) else None

    def model(theta):
        sc = _scenario(cfg, paths, theta)
        perf = evaluate(sc.imager, sc.target, sc.task, ranges, atmosphere=sc.atmosphere,
                        enhancement=sc.enhancement, probabilities=probs)
        if probs is None:
            return perf.probability, jnp.zeros((0,)), jnp.zeros((0,), bool)
        return perf.probability, perf.range_at_probability, perf.bracketed

    return model


def _jacobian(cfg, paths, range_km):
    """(theta [k], R* [j]) -> d/d(theta, s) of P(theta) at the ranges [range_km..., R* + s],
    [m + j, k + 1], at s = 0: the first k columns dP/dtheta, the last dP/dR at the R* rows
    (P at one range depends on that range only, so one shift of every R* gives each row's
    own derivative)."""
    ranges = jnp.asarray(range_km)

    def probability(z, r_star):
        sc = _scenario(cfg, paths, z[:-1])
        at = jnp.concatenate([ranges, r_star + z[-1]])
        return evaluate(sc.imager, sc.target, sc.task, at, atmosphere=sc.atmosphere,
                        enhancement=sc.enhancement).probability

    def jacobian(theta, r_star):
        return jax.jacfwd(probability)(jnp.append(theta, 0.0), r_star)

    return jacobian


def _range_gradient(jac, bracketed):
    """dR*/dtheta [j, k], km per input unit, from :func:`_jacobian`'s rows of R* [j, k + 1]:
    -(dP/dtheta)/(dP/dR) (implicit-function theorem); 0 where p is not bracketed or
    dP/dR = 0."""
    dp_dr = jac[:, -1]
    ok = bracketed & (dp_dr != 0.0)
    return np.where(ok[:, None], -jac[:, :-1] / np.where(ok, dp_dr, 1.0)[:, None], 0.0)


@functools.lru_cache(maxsize=8)
def _compiled(key: str, kind: str):
    """The jitted batch ("batch": theta [w, k] -> outputs [w, ...]) or Jacobian
    ("jacobian": (theta [k], R* [j]) -> [m + j, k + 1], :func:`_jacobian`) of the model a
    key describes (JSON of config, paths, ranges, probabilities; the config's tables in
    their own order, floats written exactly): one trace per model and kind in a process."""
    spec = json.loads(key)
    if kind == "batch":
        return jax.jit(jax.vmap(_model(spec["config"], spec["paths"], spec["range_km"],
                                       spec["probabilities"])))
    return jax.jit(_jacobian(spec["config"], spec["paths"], spec["range_km"]))


def _check_arguments(n_samples, seed, percentiles, probabilities):
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or \
            not 2 <= n_samples <= MAX_SAMPLES:
        raise ParameterError(f"n_samples = {n_samples!r}: an integer from 2 to {MAX_SAMPLES}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or \
            not 0 <= seed < 2**32:
        raise ParameterError(f"seed = {seed!r}: an integer from 0 to 2^32 - 1")
    q = np.atleast_1d(np.asarray(percentiles, float))
    if q.ndim != 1 or q.size == 0 or not np.all((q > 0.0) & (q < 100.0)):
        raise ParameterError(f"percentiles = {percentiles!r}: one or more numbers, each "
                             "strictly between 0 and 100")
    p = np.atleast_1d(np.asarray(probabilities, float)) if len(np.atleast_1d(
        probabilities)) else np.zeros(0)
    if p.ndim != 1 or not np.all((p > 0.0) & (p < 1.0)):
        raise ParameterError(f"probabilities = {probabilities!r}: each strictly between 0 "
                             "and 1")
    return q, p


def _config(scenario, inputs):
    """The validated config with its ``[uncertainty]`` section (``inputs`` replacing it)."""
    if isinstance(scenario, str):
        cfg = load_config(scenario)
    elif isinstance(scenario, dict):
        cfg = scenario
    else:
        raise TypeError(f"scenario: a scenario name, a file path or a config dict "
                        f"(ttpjax.scenarios.load_config), not {type(scenario).__name__}")
    if inputs is not None:
        if not isinstance(inputs, dict):
            raise ParameterError(f"inputs = {inputs!r}: a table {{key: distribution table}} "
                                 "like a scenario's [uncertainty] section")
        cfg = {**cfg, "uncertainty": inputs}
    cfg = validate_config(cfg)
    if not cfg["uncertainty"]:
        raise ParameterError("uncertainty: no uncertain inputs; give the scenario an "
                             "[uncertainty] section (e.g. v50 = {dist = \"lognormal\", "
                             "sigma = 0.2}) or inputs={...}")
    return cfg


def uncertainty(scenario, n_samples: int, *, seed: int = 0, percentiles=(5, 50, 95),
                probabilities=(0.5,), inputs: dict | None = None,
                delta_method: bool = True) -> UncertaintyResult:
    """Monte Carlo and delta-method bands of P(R) and of R(p) for a scenario's inputs.

    Args:
        scenario: an embedded scenario name, a file path, or a config dict
            (:func:`ttpjax.scenarios.load_config`).
        n_samples: Monte Carlo samples, 2 to :data:`MAX_SAMPLES`.
        seed: the ``jax.random`` seed of the draws (same seed, same numbers).
        percentiles: the percentiles of the bands, each in (0, 100).
        probabilities: the probabilities (each in (0, 1); may be empty) whose ranges
            R(p), km, are solved for in every sample.
        inputs: ``{key: distribution table}`` used instead of the scenario's
            ``[uncertainty]`` section (the same grammar and checks,
            :mod:`ttpjax.scenarios.uncertainty`).
        delta_method: also compute the first-order band from the exact derivatives.

    Returns:
        An :class:`UncertaintyResult`. Every input is checked before any computation;
        ParameterError naming the key and its valid range otherwise.
    """
    q, p = _check_arguments(n_samples, seed, percentiles, probabilities)
    cfg = _config(scenario, inputs)
    laws = input_distributions(cfg)
    paths = list(laws)
    nominal = nominal_config(cfg)
    range_km = np.asarray(build(nominal).range_km, float)
    key = json.dumps({"config": {**nominal, "uncertainty": {}}, "paths": paths,
                      "range_km": range_km.tolist(), "probabilities": p.tolist()})
    theta0 = np.array([float(get_value(nominal, path)) for path in paths])
    u = np.asarray(jax.random.uniform(jax.random.PRNGKey(int(seed)),
                                      (int(n_samples), len(paths)), jnp.float64))
    samples = np.stack([np.asarray(law.sample(u[:, i])) for i, law in
                        enumerate(laws.values())], axis=1)
    rows = np.concatenate([theta0[None, :], samples])  # row 0: the scenario's values
    width = min(CHUNK, rows.shape[0])
    prob, r_at, ok = map_chunks(_compiled(key, "batch"), [rows], width)
    p_s, r_s = prob[1:], r_at[1:]
    z = np.array([statistics.NormalDist().inv_cdf(x / 100.0) for x in q])
    var = np.array([law.variance() for law in laws.values()])
    delta = dict(delta_sd=None, delta_percentiles=None, range_delta_sd=None,
                 range_delta_percentiles=None, gradient_probability=None,
                 gradient_range=None)
    if delta_method:
        jac = np.asarray(_compiled(key, "jacobian")(jnp.asarray(theta0),
                                                    jnp.asarray(r_at[0], float)))
        m = range_km.size
        jac_p, jac_r = jac[:m, :-1], _range_gradient(jac[m:], ok[0])
        sd_p, sd_r = np.sqrt(jac_p**2 @ var), np.sqrt(jac_r**2 @ var)
        delta = dict(delta_sd=sd_p,
                     delta_percentiles=np.clip(prob[0] + z[:, None] * sd_p, 0.0, 1.0),
                     range_delta_sd=sd_r,
                     range_delta_percentiles=r_at[0] + z[:, None] * sd_r,
                     gradient_probability=jac_p, gradient_range=jac_r)
    return UncertaintyResult(
        scenario=cfg["name"], n_samples=int(n_samples), seed=int(seed), inputs=laws,
        percentiles=q, probabilities=p, range_km=range_km, probability=prob[0],
        probability_mean=p_s.mean(axis=0), probability_sd=p_s.std(axis=0, ddof=1),
        probability_percentiles=np.percentile(p_s, q, axis=0),
        range_at_probability=r_at[0], range_bracketed=ok[0],
        range_percentiles=np.percentile(r_s, q, axis=0).reshape(q.size, p.size),
        range_bracketed_fraction=ok[1:].mean(axis=0),
        samples=samples, probability_samples=p_s, range_samples=r_s, **delta)


class _CallableModule(types.ModuleType):
    """This module, callable as :func:`uncertainty` (``ttpjax.uncertainty(...)``)."""

    def __call__(self, *args, **kwargs):
        return uncertainty(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
