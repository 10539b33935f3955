"""What every imager front end shares: config validation with display and observer tables,
and the check of an object's concrete fields against the same tables."""

from __future__ import annotations

import dataclasses
import functools
from typing import ClassVar

import equinox as eqx

from ..display import DISPLAY_DOMAIN
from ..params import Domain, check_fields, params_by_name
from ..system import OBSERVER_DOMAIN


@functools.cache
def field_params(cls) -> dict:
    """Field name -> Param of a front-end class: the ``DOMAIN`` Param of the field's name,
    or the one ``FIELD_PARAMS`` maps it to. Fields without one (sub-objects such as the
    display and observer, which check themselves, or MTF chains) are left out."""
    names = [f.name for f in dataclasses.fields(cls)]
    return params_by_name(cls.DOMAIN, cls.FIELD_PARAMS, names)


class FrontEnd(eqx.Module):
    """Base of the front ends: ``DOMAIN`` validates the ``[imager]`` table of a scenario.

    Subclasses define ``DOMAIN``, ``from_config(cfg)``, ``system()`` (or, with
    ``range_dependent = True``, ``system_at(range_km)``) and ``spec()``; they may override
    :meth:`check_config` for checks that involve several keys (e.g. detector <= pitch).

    At construction the concrete field values are checked against the same Params
    (:func:`field_params`, :func:`ttpjax.params.check_fields`; JAX tracers pass), then
    :meth:`check_consistency` runs the cross-field checks. ``FIELD_PARAMS`` maps a field
    whose name is not a ``DOMAIN`` key to the Param that bounds it (a ``DOMAIN`` key, or
    a Param).
    """

    DOMAIN: ClassVar[Domain]
    FIELD_PARAMS: ClassVar[dict] = {}
    range_dependent: ClassVar[bool] = False

    def __check_init__(self):
        cls = type(self)
        params = field_params(cls)
        values = vars(self)  # the fields, without a Module attribute lookup each
        check_fields(cls.__name__, {n: values[n] for n in params}, params)
        cls.check_consistency(self)  # unbound: a bound-method lookup builds a module

    def check_consistency(self) -> None:
        """Cross-field checks on concrete values (raise ttpjax.params.ParameterError)."""

    @classmethod
    def validate_config(cls, body: dict) -> dict:
        """Validate the ``[imager]`` table (without ``type``) and its display/observer tables."""
        cfg = cls.DOMAIN.validate(body, "imager")
        if "display" in cfg:
            cfg["display"] = DISPLAY_DOMAIN.validate(cfg["display"], "imager.display")
        if "observer" in cfg:
            cfg["observer"] = OBSERVER_DOMAIN.validate(cfg["observer"], "imager.observer")
        return cls.check_config(cfg)

    @classmethod
    def check_config(cls, cfg: dict) -> dict:
        """Cross-key checks; return cfg (raise ttpjax.params.ParameterError on failure)."""
        return cfg
