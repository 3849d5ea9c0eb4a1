"""The :class:`Model` handle every builder returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from flexmbs.models.parameters import ParameterSet

__all__ = ["Model", "ModelError"]


class ModelError(ValueError):
    """A model cannot be built from the given structure/parameters (one-line message)."""


@dataclass
class Model:
    """A built (assembled or assemblable) Exudyn system with named handles.

    Attributes
    ----------
    kind
        Short name, e.g. ``"arm_rigid_2d"``, ``"arm_ffrf"``, ``"arm_beam2d"``.
    params
        The parameter set it was built from.
    options
        Structural options (documented by the builder), JSON-serialisable.
    system_container, mbs
        The Exudyn ``SystemContainer`` and ``MainSystem``.
    sensors
        Named sensor numbers (``storeInternal=True``).
    handles
        Other named item numbers (nodes, markers, objects).
    read_outputs
        ``read_outputs(model) -> dict[str, np.ndarray]`` after a solve, giving the
        standard outputs of the model family (arm: ``time_s``,
        ``joint_angles_rad`` (n, 2), ``tip_position_m`` (n, 2),
        ``link_deflection_m`` (n, 2)).
    info
        Facts about the build (coordinate count, mesh size, mode frequencies...).
    """

    kind: str
    params: ParameterSet
    options: dict[str, Any]
    system_container: Any
    mbs: Any
    sensors: dict[str, int] = field(default_factory=dict)
    handles: dict[str, Any] = field(default_factory=dict)
    read_outputs: Callable[["Model"], dict[str, np.ndarray]] | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def sensor_data(self, name: str) -> np.ndarray:
        """Stored data of sensor ``name``: column 0 time, then values."""
        if name not in self.sensors:
            raise KeyError(f"model '{self.kind}' has no sensor '{name}'; has: {', '.join(self.sensors)}")
        return np.asarray(self.mbs.GetSensorStoredData(self.sensors[name]))
