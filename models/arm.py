"""The two-link arm of seed 001: one entry point for every model family.

``build_arm(params, flexible=True, n_modes=1)`` follows DESIGN.md convention 6:
structure (family, mode count, interface, dimension) plus parameters, returning
a :class:`~flexmbs.models.base.Model` that is neither solved nor plotted.
"""

from __future__ import annotations

from flexmbs.models.arm_common import ArmOptions, DEFAULT_MESH_SIZE_M
from flexmbs.models.base import Model, ModelError
from flexmbs.models.parameters import ParameterSet

__all__ = ["build_arm", "ARM_FAMILIES"]

ARM_FAMILIES = ("rigid", "ffrf", "beam")


def build_arm(
    params: ParameterSet,
    flexible: bool = True,
    n_modes: int = 1,
    interface: str = "clamped_free",
    family: str | None = None,
    dim: int = 2,
    options: ArmOptions | None = None,
    mesh_size_m: float = DEFAULT_MESH_SIZE_M,
    n_elements_per_link: int = 8,
    lock_joints: bool = False,
) -> Model:
    """Build the arm.

    Parameters
    ----------
    params
        An ``arm_ti6al4v``-schema parameter set.
    flexible
        ``False``: rigid links; ``True``: FFRF reduced-order links (unless ``family`` says otherwise).
    n_modes
        In-plane bending modes retained per link (FFRF; default 1 as in the seed).
    interface
        ``"clamped_free"`` (default; modes of a link clamped at its proximal joint) or
        ``"craig_bampton"`` (static modes at both joint faces plus fixed-interface modes).
    family
        ``"rigid"``, ``"ffrf"`` or ``"beam"`` (geometrically exact 2D beam reference);
        overrides ``flexible``.
    dim
        Rigid arm only: 2 (planar bodies, default) or 3.
    options
        :class:`ArmOptions` (section side in plane, gravity, start pose).
    mesh_size_m
        FFRF mesh size (second-order tetrahedra).
    n_elements_per_link
        Beam reference elements per link.
    lock_joints
        FFRF only: weld the joints (for locked-joint eigenfrequencies).
    """
    fam = family or ("ffrf" if flexible else "rigid")
    if fam not in ARM_FAMILIES:
        raise ModelError(f"unknown arm family '{fam}'; allowed: {', '.join(ARM_FAMILIES)}")
    if not isinstance(n_modes, int) or n_modes < 1:
        raise ModelError(f"n_modes = {n_modes!r}; must be an integer >= 1")
    if interface not in ("clamped_free", "craig_bampton"):
        raise ModelError(f"interface '{interface}' is not allowed; allowed: clamped_free, craig_bampton")
    opts = options or ArmOptions()
    if fam == "rigid":
        from flexmbs.models.arm_rigid import build_arm_rigid

        if dim not in (2, 3):
            raise ModelError(f"dim = {dim}; the rigid arm is built in 2 or 3 dimensions")
        return build_arm_rigid(params, opts, dim=dim)
    if fam == "beam":
        from flexmbs.models.arm_beam import build_arm_beam2d

        if n_elements_per_link < 1:
            raise ModelError(f"n_elements_per_link = {n_elements_per_link}; must be >= 1")
        return build_arm_beam2d(params, opts, n_elements_per_link=n_elements_per_link)
    from flexmbs.models.arm_flexible import build_arm_flexible

    if not (mesh_size_m > 0):
        raise ModelError(f"mesh_size_m = {mesh_size_m}; must be > 0")
    return build_arm_flexible(
        params, opts, n_modes=n_modes, interface=interface, mesh_size_m=mesh_size_m, lock_joints=lock_joints
    )
