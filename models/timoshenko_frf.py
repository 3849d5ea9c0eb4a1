"""FRFs of the stepped Timoshenko FE roller on damped bearing springs (one bending plane).

The higher-fidelity reference for a virtual experiment: the same element as
:mod:`flexmbs.models.timoshenko_fe` (interdependent interpolation, consistent
mass), assembled here with damping ``D = beta K_beam + D_bearings`` and solved
directly, ``(K - w^2 M + i w D) q = b``, at every frequency. The mesh has a
node at every section boundary, bearing, excitation and sensor position, so
inputs and outputs are nodal deflections (no interpolation).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
import scipy.linalg

from flexmbs.models.base import ModelError
from flexmbs.models.timoshenko_fe import DEFAULT_N_ELEMENTS, BeamSpring, _check_sections, _mesh, element_matrices

__all__ = ["roller_beam_frf"]

_POWER = {"receptance": 0, "mobility": 1, "accelerance": 2}


def roller_beam_frf(geometry: Any, freq_hz: np.ndarray, input_y_m: float, output_y_m: Sequence[float], *,
                    bearing_springs: tuple[float, float] | None = None,
                    bearing_damping: tuple[float, float] = (0.0, 0.0), damping_beta_s: float = 0.0,
                    kind: str = "accelerance", n_elements: int = DEFAULT_N_ELEMENTS) -> np.ndarray:
    """Deflection FRFs (n_out, n_freq) from a unit transverse force at ``input_y_m``.

    Parameters
    ----------
    geometry
        :class:`~flexmbs.models.roller_geometry.RollerGeometry` (``sections``, ``bearing_y_m``).
    freq_hz
        Frequencies, Hz (> 0 when free-free).
    input_y_m, output_y_m
        Force and response positions along the axis, m.
    bearing_springs
        ``(translational_n_per_m, rotational_n_m_per_rad)`` at each bearing; None: free-free.
    bearing_damping
        ``(translational_n_s_per_m, rotational_n_m_s_per_rad)`` at each bearing.
    damping_beta_s
        Stiffness-proportional damping of the beam, s.
    kind
        ``receptance``, ``mobility`` or ``accelerance``.
    """
    if kind not in _POWER:
        raise ModelError(f"FRF kind '{kind}' is not one of {', '.join(_POWER)}")
    sections = geometry.sections
    _check_sections(sections)
    f = np.asarray(freq_hz, dtype=float).ravel()
    if f.size == 0 or np.any(~np.isfinite(f)) or np.any(f <= 0):
        raise ModelError("roller_beam_frf: frequencies must be finite and > 0")
    bearings = list(geometry.bearing_y_m) if bearing_springs is not None else []
    marks = [BeamSpring(float(y)) for y in [input_y_m, *output_y_m]]
    y, owner = _mesh(sections, [BeamSpring(float(b)) for b in bearings] + marks, int(n_elements))
    ndof = 2 * y.size
    k = np.zeros((ndof, ndof))
    m = np.zeros((ndof, ndof))
    for e, si in enumerate(owner):
        s = sections[si]
        ke, me = element_matrices(s.ei_n_m2, s.kga_n, s.mass_per_length_kg_per_m, s.rotary_inertia_per_length_kg_m, y[e + 1] - y[e])
        sl = slice(2 * e, 2 * e + 4)
        k[sl, sl] += ke
        m[sl, sl] += me
    d = float(damping_beta_s) * k
    if bearing_springs is not None:
        kt, kr = bearing_springs
        ct, cr = bearing_damping
        for yb in bearings:
            i = int(np.argmin(np.abs(y - yb)))
            k[2 * i, 2 * i] += kt
            k[2 * i + 1, 2 * i + 1] += kr
            d[2 * i, 2 * i] += ct
            d[2 * i + 1, 2 * i + 1] += cr

    def node(yq: float) -> int:
        i = int(np.argmin(np.abs(y - yq)))
        if abs(y[i] - yq) > 1e-9 * max(1.0, abs(yq)):
            raise ModelError(f"roller_beam_frf: no node at y = {yq:g} m")
        return i

    b = np.zeros(ndof)
    b[2 * node(input_y_m)] = 1.0
    out = np.array([2 * node(yo) for yo in output_y_m])
    h = np.empty((out.size, f.size), dtype=complex)
    p = _POWER[kind]
    for j, fj in enumerate(f):
        w = 2.0 * math.pi * fj
        q = scipy.linalg.solve(k - w * w * m + 1j * w * d, b, check_finite=False)
        h[:, j] = q[out] * (1j * w) ** p
    return h
