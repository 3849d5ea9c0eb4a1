"""The nip contact law (flexmbs.models.contact): C++ (symbolic) vs Python, separation, width shares.

The law is checked three ways: the plain-Python function against hand values;
the Exudyn symbolic user function (``sf.Evaluate``, C++) and the Python user
function against it at many states (relative tolerance 1e-12: the same
arithmetic in another order); and in a tiny Exudyn system (two masses on
bearing springs pressed together by an infeed) against the closed-form static
force and during a dynamic separation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexmbs.models.base import ModelError
from flexmbs.models.contact import (
    coverage_prestep,
    nip_force_n,
    nip_spring_positions_m,
    nip_spring_user_function,
    set_coverage,
)

A1 = 2.0e7  # N/m² per unit width (REFERENCE.md: 2e6..4e7)
A2 = 3.0e11  # N/m³
A3 = -1.0e15  # N/m⁴
DC = 2.0e3  # N·s/m²
SHARE = 0.1625  # m: 1.30 m / 8
INFEED_M = 50e-6
L0_M = 0.075 + 0.100  # R_p + R_a


def _law_states(n: int = 4000, seed: int = 1):
    rng = np.random.default_rng(seed)
    d = rng.uniform(-60e-6, 120e-6, n)
    d[:50] = 0.0  # exactly touching
    d[50:100] = -rng.uniform(0, 1e-3, 50)  # far apart
    rate = rng.uniform(-0.05, 0.05, n)
    rate[100:200] = -rng.uniform(0.05, 5.0, 100)  # separating fast: the damper alone would pull
    c = rng.uniform(0, 1, n)
    c[200:250] = 0.0
    c[250:300] = 1.0
    return d, rate, c


# ----------------------------------------------------------------------------
# the plain-Python law
# ----------------------------------------------------------------------------


def test_python_law_hand_values():
    d, rate = 40e-6, 0.01
    expected = SHARE * 0.7 * (A1 * d + A2 * d**2 + A3 * d**3 + DC * rate)
    assert nip_force_n(d, rate, 0.7, SHARE, A1, A2, A3, DC) == pytest.approx(expected, rel=1e-14)
    assert isinstance(nip_force_n(d, rate, 0.7, SHARE, A1, A2, A3, DC), float)


def test_python_law_zero_while_separated_and_never_pulls():
    d, rate, c = _law_states()
    f = nip_force_n(d, rate, c, SHARE, A1, A2, A3, DC)
    assert f.shape == d.shape
    assert np.all(f >= 0.0)
    sep = d <= 0
    assert np.all(f[sep] == 0.0) and not np.any(np.signbit(f[sep]))  # exactly +0.0
    pulling = (d > 0) & (SHARE * c * (A1 * d + A2 * d**2 + A3 * d**3 + DC * rate) < 0)
    assert pulling.sum() > 10  # the states include would-pull cases
    assert np.all(f[pulling] == 0.0)
    assert np.all(f[c == 0] == 0.0)


def test_python_law_broadcasts_per_spring_coverage():
    c = np.array([0.0, 0.5, 1.0])
    f = nip_force_n(30e-6, 0.0, c, SHARE, A1, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(f, SHARE * c * A1 * 30e-6, rtol=1e-14)


# ----------------------------------------------------------------------------
# C++ (symbolic) and Python user functions against the law
# ----------------------------------------------------------------------------


@pytest.fixture()
def mbs():
    import exudyn as exu

    sc = exu.SystemContainer()
    return sc, sc.AddSystem()


def test_symbolic_and_python_user_functions_match_law_at_many_states(mbs):
    _, m = mbs
    sf = nip_spring_user_function(m, A1, A2, A3, DC, SHARE, mode="symbolic")
    pf = nip_spring_user_function(m, A1, A2, A3, DC, SHARE, mode="python")
    d, rate, c = _law_states()
    expected_tension = -nip_force_n(d, rate, c, SHARE, A1, A2, A3, DC)
    # deltaL = distance - referenceLength = -d; deltaL_t = -d_dot; the coverage rides in "stiffness";
    # the connector's own damping (7.0) and force (13.0) arguments must be ignored.
    cpp = np.array([sf.Evaluate(m, 0.0, 0, -di, -ri, ci, 7.0, 13.0) for di, ri, ci in zip(d, rate, c)])
    py = np.array([pf(m, 0.0, 0, -di, -ri, ci, 7.0, 13.0) for di, ri, ci in zip(d, rate, c)])
    np.testing.assert_allclose(cpp, expected_tension, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(py, expected_tension, rtol=1e-12, atol=0.0)
    sep = (d <= 0) | (expected_tension == 0)
    assert np.all(cpp[sep] == 0.0) and np.all(py[sep] == 0.0)  # exactly zero, not tiny
    assert np.all(cpp <= 0.0) and np.all(py <= 0.0)  # tension never positive: no pulling


def test_user_function_bad_input_is_one_line(mbs):
    _, m = mbs
    for kwargs, word in [
        (dict(a1=-1.0), "negative stiffness"),
        (dict(damping=-1.0), "negative damping"),
        (dict(width_share_m=0.0), "width share"),
        (dict(a2=math.nan), "finite"),
        (dict(mode="fortran"), "allowed"),
    ]:
        args = dict(a1=A1, a2=A2, a3=A3, damping=DC, width_share_m=SHARE) | kwargs
        with pytest.raises(ModelError, match=word) as err:
            nip_spring_user_function(m, **args)
        assert "\n" not in str(err.value)


# ----------------------------------------------------------------------------
# width shares
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 2, 5, 8, 33])
def test_spring_positions_cover_the_print_width(n):
    y, dy = nip_spring_positions_m(1.30, n)
    assert y.shape == dy.shape == (n,)
    assert dy.sum() == pytest.approx(1.30, rel=1e-14)
    assert y.mean() == pytest.approx(0.0, abs=1e-15)  # centred
    edges = np.append(y - dy / 2, y[-1] + dy[-1] / 2)
    np.testing.assert_allclose(np.diff(edges), dy, rtol=1e-12)
    assert edges[0] == pytest.approx(-0.65) and edges[-1] == pytest.approx(0.65)


def test_total_law_force_independent_of_spring_count():
    forces = []
    for n in (1, 4, 8, 16, 31):
        _, dy = nip_spring_positions_m(1.30, n)
        forces.append(nip_force_n(INFEED_M, 0.0, 0.8, dy, A1, A2, A3, DC).sum())
    np.testing.assert_allclose(forces, forces[0], rtol=1e-13)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan])
def test_spring_positions_bad_width(bad):
    with pytest.raises(ModelError, match="print width"):
        nip_spring_positions_m(bad, 8)


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_spring_positions_bad_count(bad):
    with pytest.raises(ModelError, match="integer"):
        nip_spring_positions_m(1.3, bad)


# ----------------------------------------------------------------------------
# a tiny Exudyn system: two masses on bearing springs, pressed together by an infeed
# ----------------------------------------------------------------------------

K_BEARING = 3.0e7  # N/m
D_BEARING = 2.0e4  # N·s/m
MASS_KG = 100.0


def _two_masses(n_springs: int, a2=0.0, a3=0.0, mode="symbolic", coverage=1.0):
    """Mass A at x = 0, mass B at x = L0 - infeed, each on a Cartesian bearing spring to ground at its
    reference; n nip springs (shares of 1.30 m) between them with referenceLength L0."""
    import exudyn as exu
    from exudyn.itemInterface import (
        MarkerBodyPosition,
        MassPoint,
        NodePoint,
        ObjectConnectorCartesianSpringDamper,
        ObjectConnectorSpringDamper,
        ObjectGround,
        SensorObject,
        SensorNode,
        LoadForceVector,
    )

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddObject(ObjectGround())
    xb = L0_M - INFEED_M
    markers = []
    nodes = []
    for x in (0.0, xb):
        node = mbs.AddNode(NodePoint(referenceCoordinates=[x, 0.0, 0.0]))
        body = mbs.AddObject(MassPoint(nodeNumber=node, mass=MASS_KG))
        mg = mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[x, 0.0, 0.0]))
        mb = mbs.AddMarker(MarkerBodyPosition(bodyNumber=body, localPosition=[0.0, 0.0, 0.0]))
        mbs.AddObject(ObjectConnectorCartesianSpringDamper(markerNumbers=[mg, mb], stiffness=[K_BEARING] * 3,
                                                           damping=[D_BEARING] * 3))
        markers.append(mb)
        nodes.append(node)
    _, dy = nip_spring_positions_m(1.30, n_springs)
    keep, springs, sensors = [], [], []
    for share in dy:
        uf = nip_spring_user_function(mbs, A1, a2, a3, DC, float(share), mode=mode)
        keep.append(uf)
        co = mbs.AddObject(ObjectConnectorSpringDamper(markerNumbers=[markers[0], markers[1]], referenceLength=L0_M,
                                                       stiffness=coverage, damping=0.0,
                                                       springForceUserFunction=uf))
        springs.append(co)
        sensors.append(mbs.AddSensor(SensorObject(objectNumber=co, storeInternal=True,
                                                  outputVariableType=exu.OutputVariableType.Force)))
    s_pos = [mbs.AddSensor(SensorNode(nodeNumber=nd, storeInternal=True,
                                      outputVariableType=exu.OutputVariableType.Position)) for nd in nodes]
    s_vel = [mbs.AddSensor(SensorNode(nodeNumber=nd, storeInternal=True,
                                      outputVariableType=exu.OutputVariableType.Velocity)) for nd in nodes]
    load = mbs.AddLoad(LoadForceVector(markerNumber=markers[1], loadVector=[0.0, 0.0, 0.0]))
    mbs.Assemble()
    return dict(sc=sc, mbs=mbs, keep=keep, springs=springs, sensors=sensors, s_pos=s_pos, s_vel=s_vel,
                load=load, nodes=nodes, dy=dy)


def _static(sys_):
    import exudyn as exu

    ss = exu.SimulationSettings()
    ss.staticSolver.verboseMode = 0
    ss.solution.file.write = False
    ss.staticSolver.newton.relativeTolerance = 1e-12
    ss.staticSolver.newton.absoluteTolerance = 1e-6
    assert sys_["mbs"].SolveStatic(ss, updateInitialValues=True)
    mbs = sys_["mbs"]
    xa = mbs.GetNodeOutput(sys_["nodes"][0], exu.OutputVariableType.Position)[0]
    xb = mbs.GetNodeOutput(sys_["nodes"][1], exu.OutputVariableType.Position)[0]
    # Force output of ObjectConnectorSpringDamper: the 3-vector tension * unit vector (marker 0 -> 1, here +x)
    forces = np.array([-mbs.GetObjectOutput(o, exu.OutputVariableType.Force)[0] for o in sys_["springs"]])
    return L0_M - (xb - xa), forces


@pytest.mark.parametrize("mode", ["symbolic", "python"])
@pytest.mark.parametrize("coverage", [1.0, 0.5])
def test_static_force_matches_closed_form(mode, coverage):
    """Linear law: F = a1 W c d and, with both bearings, d = e - 2 F / k_b => F = a1 W c e / (1 + 2 a1 W c / k_b)."""
    sys_ = _two_masses(1, mode=mode, coverage=1.0)
    set_coverage(sys_["mbs"], sys_["springs"], [coverage])  # the coverage channel, as a pre-step would
    d, forces = _static(sys_)
    k_nip = A1 * 1.30 * coverage
    f_expected = k_nip * INFEED_M / (1.0 + 2.0 * k_nip / K_BEARING)
    assert forces[0] == pytest.approx(A1 * 1.30 * coverage * d, rel=1e-9)
    assert forces[0] == pytest.approx(f_expected, rel=1e-6)
    assert 0 < d < INFEED_M


def test_static_total_force_independent_of_spring_count():
    totals = []
    for n in (1, 3, 8):
        sys_ = _two_masses(n, a2=A2, a3=A3)
        d, forces = _static(sys_)
        np.testing.assert_allclose(forces, forces[0], rtol=1e-12)
        expected = 1.30 * (A1 * d + A2 * d**2 + A3 * d**3)
        assert forces.sum() == pytest.approx(expected, rel=1e-9)
        totals.append(forces.sum())
    np.testing.assert_allclose(totals, totals[0], rtol=1e-8)


@pytest.mark.parametrize("mode", ["symbolic", "python"])
def test_dynamic_separation_force_exactly_zero_and_law_in_the_loop(mode):
    """After the static preload, B is pulled away by a load ramp to 1.5 k_b e over 40 ms: the nip opens
    (quasi-statically at P = k_b e, t = 26.7 ms) and its force is exactly 0 whenever the overlap is <= 0;
    while in contact the recorded force is the law at the recorded overlap and rate (rtol 1e-9).
    The coverage pre-step halves c at t = 10.5 ms, while the rollers are still in contact."""
    from flexmbs.models.solver import exudyn_settings, solver_settings

    sys_ = _two_masses(2, a2=A2, a3=A3, mode=mode)
    mbs = sys_["mbs"]
    _, f_static = _static(sys_)

    t_switch = 0.0105

    def cov(t):
        return np.full(2, 1.0 if t < t_switch else 0.5)

    mbs.SetPreStepUserFunction(coverage_prestep(mbs, sys_["springs"], cov))
    pull = 1.5 * K_BEARING * INFEED_M

    def ramp(mbs_, t, load):
        return [pull * min(t / 0.04, 1.0), 0.0, 0.0]

    mbs.SetLoadParameter(sys_["load"], "loadVectorUserFunction", ramp)
    h = 1e-4
    ss = exudyn_settings(solver_settings(step_s=h, spectral_radius=0.9), 0.06)
    mbs.SolveDynamic(ss)
    force = np.column_stack([-mbs.GetSensorStoredData(s)[:, 1] for s in sys_["sensors"]])  # x of tension*unit vector
    t = mbs.GetSensorStoredData(sys_["s_pos"][0])[:, 0]
    xa = mbs.GetSensorStoredData(sys_["s_pos"][0])[:, 1]
    xb = mbs.GetSensorStoredData(sys_["s_pos"][1])[:, 1]
    va = mbs.GetSensorStoredData(sys_["s_vel"][0])[:, 1]
    vb = mbs.GetSensorStoredData(sys_["s_vel"][1])[:, 1]
    d = L0_M - (xb - xa)
    rate = -(vb - va)
    assert np.all(force >= 0.0)
    sep = d <= 0
    assert sep.sum() > 200 and d[-1] < -20e-6  # separated: B rests 1.5 e out, the gap is 0.5 e = 25 um
    assert np.all(force[sep] == 0.0)
    # the law in the loop (skip t = 0: the pre-step has not run yet)
    c = np.array([cov(ti - 0.9 * h) for ti in t[1:]])
    expected = nip_force_n(d[1:, None], rate[1:, None], c, sys_["dy"][None, :], A1, A2, A3, DC)
    np.testing.assert_allclose(force[1:], expected, rtol=1e-9, atol=1e-9 * f_static.max())
    assert np.all(force[(t < 0.02) & (t > 0)] > 0)  # in contact before the opening, across the coverage switch
    i = np.searchsorted(t, t_switch)
    assert force[i + 2, 0] == pytest.approx(0.5 * force[i - 1, 0], rel=0.02)  # the coverage reached the C++ law


def test_coverage_prestep_writes_only_changes():
    class Recorder:
        def __init__(self):
            self.calls = []

        def SetObjectParameter(self, obj, name, value):  # noqa: N802 - Exudyn's name
            self.calls.append((obj, name, value))

    rec = Recorder()
    f = coverage_prestep(rec, [4, 5], lambda t: np.array([1.0, 0.5 if t < 1 else 0.25]))
    assert f(rec, 0.0) is True and len(rec.calls) == 2
    f(rec, 0.5)
    assert len(rec.calls) == 2  # nothing changed
    f(rec, 1.5)
    assert rec.calls[-1] == (5, "stiffness", 0.25) and len(rec.calls) == 3
    f(rec, 0.0)  # time went back: a new run rewrites everything
    assert len(rec.calls) == 5


def test_set_coverage_rejects_bad_values(mbs):
    _, m = mbs
    with pytest.raises(ModelError, match=r"\[0, 1\]"):
        set_coverage(m, [0], [1.5])
    with pytest.raises(ModelError, match="nip springs"):
        set_coverage(m, [0, 1], [1.0])
