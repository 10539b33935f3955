"""What every imager front end shares: config validation with display and observer tables."""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx

from ..display import DISPLAY_DOMAIN
from ..params import Domain
from ..system import OBSERVER_DOMAIN


class FrontEnd(eqx.Module):
    """Base of the front ends: ``DOMAIN`` validates the ``[imager]`` table of a scenario.

    Subclasses define ``DOMAIN``, ``from_config(cfg)``, ``system()`` (or, with
    ``range_dependent = True``, ``system_at(range_km)``) and ``spec()``; they may override
    :meth:`check_config` for checks that involve several keys (e.g. detector <= pitch).
    """

    DOMAIN: ClassVar[Domain]
    range_dependent: ClassVar[bool] = False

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
