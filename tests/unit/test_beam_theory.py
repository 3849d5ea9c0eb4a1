"""Known answers, limits and convergence for flexmbs.models.beam_theory.

Reference values: Euler–Bernoulli roots beta L from the textbook tables quoted in
REFERENCE.md (5 significant digits, hence abs 1e-4); seed 001 link 1 geometry
and material from REFERENCE.md / parameter set ``arm_ti6al4v``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexmbs.models import beam_theory as bt
from flexmbs.models.beam_theory import BeamTheoryError

# seed 001, link 1: 10 mm side in the plane of bending (DESIGN.md default)
E_PA, RHO, NU = 110e9, 4430.0, 0.33
L1_M, H_M, B_M = 0.25, 0.010, 0.015
G_PA = E_PA / (2 * (1 + NU))
KAPPA = 10 * (1 + NU) / (12 + 11 * NU)
A_M2 = B_M * H_M
I_M4 = B_M * H_M**3 / 12


def _timo(length_m, n_modes=3, boundary="clamped-free", height_m=H_M):
    area = B_M * height_m
    inertia = B_M * height_m**3 / 12
    fn = (bt.cantilever_frequencies_timoshenko_hz if boundary == "clamped-free"
          else bt.free_free_frequencies_timoshenko_hz)
    return fn(E_PA, G_PA, RHO, area, inertia, KAPPA, length_m, n_modes)


def _eb(length_m, n_modes=3, boundary="clamped-free", height_m=H_M):
    area = B_M * height_m
    inertia = B_M * height_m**3 / 12
    fn = bt.cantilever_frequencies_eb_hz if boundary == "clamped-free" else bt.free_free_frequencies_eb_hz
    return fn(E_PA, RHO, area, inertia, length_m, n_modes)


# ----------------------------------------------------------------------------
# Euler–Bernoulli
# ----------------------------------------------------------------------------


def test_cantilever_beta_l_textbook_roots():
    assert np.allclose(bt.cantilever_beta_l(3), [1.8751, 4.6941, 7.8548], rtol=0, atol=1e-4)
    x = bt.cantilever_beta_l(10)
    assert np.max(np.abs(np.cos(x) * np.cosh(x) + 1) / np.cosh(x)) < 1e-13
    assert x[-1] == pytest.approx((2 * 10 - 1) * math.pi / 2, abs=1e-7)  # asymptote


def test_free_free_beta_l_textbook_roots():
    assert np.allclose(bt.free_free_beta_l(2), [4.7300, 7.8532], rtol=0, atol=1e-4)
    x = bt.free_free_beta_l(10)
    assert np.max(np.abs(np.cos(x) * np.cosh(x) - 1) / np.cosh(x)) < 1e-13
    assert x[-1] == pytest.approx((2 * 10 + 1) * math.pi / 2, abs=1e-7)


def test_seed001_link1_eb_cantilever_frequency():
    # independent formula: f1 = (1.8751)^2 / (2 pi L^2) sqrt(E I / (rho A)), I = b h^3 / 12
    f1_formula = 1.8751**2 / (2 * math.pi * L1_M**2) * math.sqrt(E_PA * (B_M * H_M**3 / 12) / (RHO * B_M * H_M))
    f1 = bt.cantilever_frequencies_eb_hz(E_PA, RHO, A_M2, I_M4, L1_M, n_modes=1)[0]
    assert f1 == pytest.approx(f1_formula, rel=5e-3)  # brief's tolerance
    assert f1 == pytest.approx(f1_formula, rel=1e-4)  # beta L printed to 5 digits: 4e-6 on f
    assert f1 == pytest.approx(129.0, rel=5e-3)  # REFERENCE.md: "about 129 Hz, not 17.6 Hz"
    assert f1 / 17.6 > 7  # the seed's claim is not an EB cantilever frequency of link 1


def test_eb_scaling_with_modulus():
    f = _eb(L1_M)
    f_soft = bt.cantilever_frequencies_eb_hz(0.7 * E_PA, RHO, A_M2, I_M4, L1_M)
    assert np.allclose(f_soft / f, math.sqrt(0.7), rtol=1e-12)  # REFERENCE.md: -30 % E gives -16.3 %
    assert 1 - math.sqrt(0.7) == pytest.approx(0.163, abs=5e-4)


def test_section_and_material_helpers():
    assert bt.rectangle_area_m2(B_M, H_M) == pytest.approx(1.5e-4, rel=1e-12)  # seed: A = 1.5e-4 m^2
    assert bt.rectangle_second_moment_m4(B_M, H_M) == pytest.approx(1.25e-9, rel=1e-12)
    assert bt.rectangle_shear_coefficient(0.0) == pytest.approx(5 / 6, rel=1e-12)
    assert bt.rectangle_shear_coefficient(0.3) == pytest.approx(13 / 15.3, rel=1e-12)
    assert bt.isotropic_shear_modulus_pa(E_PA, NU) == pytest.approx(G_PA, rel=1e-12)


# ----------------------------------------------------------------------------
# Timoshenko
# ----------------------------------------------------------------------------


@pytest.mark.parametrize("boundary", ["clamped-free", "free-free"])
def test_timoshenko_tends_to_eb_with_rate_two(boundary):
    slenderness = np.array([20.0, 40.0, 80.0, 160.0, 320.0])  # L / h
    errs = []
    for s in slenderness:
        length = s * H_M
        errs.append(1 - _timo(length, 2, boundary) / _eb(length, 2, boundary))
    errs = np.array(errs)  # (n_L, n_modes)
    assert (errs > 0).all()  # Timoshenko below EB
    assert np.all(np.diff(errs, axis=0) < 0)  # and closer as the beam gets slender
    for mode in range(2):
        log_h = np.log(1 / slenderness)
        rate = np.polyfit(log_h, np.log(errs[:, mode]), 1)[0]
        assert rate == pytest.approx(2.0, abs=0.05)  # error proportional to (h/L)^2
        local = np.diff(np.log(errs[-2:, mode])) / np.diff(log_h[-2:])
        assert local[0] == pytest.approx(2.0, abs=0.01)  # (h/L)^4 terms have died out
    assert errs[-1, 0] < 1e-4


def test_timoshenko_below_eb_for_thick_beam():
    length = 3 * H_M  # L/h = 3
    ratio = _timo(length, 4) / _eb(length, 4)
    assert (ratio < 0.95).all()
    assert np.all(np.diff(ratio) < 0)  # shear and rotary inertia matter more for higher modes


def test_seed001_link1_timoshenko_close_to_eb():
    ratio = _timo(L1_M, 3) / _eb(L1_M, 3)
    assert ratio[0] == pytest.approx(1.0, abs=2e-3)  # L/h = 25: 0.13 % lower
    assert (ratio < 1).all()


@pytest.mark.parametrize("boundary", ["clamped-free", "free-free"])
@pytest.mark.parametrize("slenderness", [25.0, 3.0])  # L/h = 3 reaches the second spectrum
def test_timoshenko_exact_matches_fe(boundary, slenderness):
    length = slenderness * H_M
    n_modes = 6 if slenderness < 5 else 5
    exact = _timo(length, n_modes, boundary)
    fe = bt.timoshenko_fe_frequencies_hz(E_PA, G_PA, RHO, A_M2, I_M4, KAPPA, length, n_modes,
                                         boundary=boundary, n_elements=400)
    # FE converges from above, error ~ n_elements^-2: below 1e-4 for these modes at 400 elements
    assert np.all(fe >= exact * (1 - 1e-7))  # upper bound, up to the FE eigen-solver's rounding (~1e-8)
    assert np.allclose(fe, exact, rtol=1e-4, atol=0)
    if slenderness < 5:
        cutoff_hz = math.sqrt(KAPPA * G_PA * A_M2 / (RHO * I_M4)) / (2 * math.pi)
        assert exact[-1] > cutoff_hz  # a mode above the cut-off frequency was found and agrees


def test_timoshenko_fe_converges_at_rate_two():
    exact = _timo(L1_M, 3)
    n_el = np.array([48, 96, 192])
    errs = np.array([bt.timoshenko_fe_frequencies_hz(E_PA, G_PA, RHO, A_M2, I_M4, KAPPA, L1_M, 3, n_elements=n)[2]
                     for n in n_el]) / exact[2] - 1
    rate = -np.polyfit(np.log(n_el), np.log(errs), 1)[0]
    assert rate == pytest.approx(2.0, abs=0.15)


# ----------------------------------------------------------------------------
# static deflection
# ----------------------------------------------------------------------------


def test_tip_deflection_eb_and_shear_against_fe_static():
    force, moment = 1.0, 0.2
    ei = E_PA * I_M4
    eb = bt.cantilever_tip_deflection_m(L1_M, E_PA, I_M4, force_n=force, moment_n_m=moment)
    assert eb == pytest.approx(force * L1_M**3 / (3 * ei) + moment * L1_M**2 / (2 * ei), rel=1e-14)
    length = 5 * H_M  # thick, so the shear term is large
    timo = bt.cantilever_tip_deflection_m(length, E_PA, I_M4, force_n=force, moment_n_m=moment,
                                          shear_modulus_pa=G_PA, area_m2=A_M2, shear_coefficient=KAPPA)
    # static solution of the interdependent-interpolation element is exact at the nodes
    ne = 4
    ke, _ = bt.timoshenko_element_matrices(ei, KAPPA * G_PA * A_M2, RHO * A_M2, RHO * I_M4, length / ne)
    k = np.zeros((2 * ne + 2, 2 * ne + 2))
    for i in range(ne):
        k[2 * i:2 * i + 4, 2 * i:2 * i + 4] += ke
    rhs = np.zeros(2 * ne + 2)
    rhs[-2], rhs[-1] = force, moment
    sol = np.linalg.solve(k[2:, 2:], rhs[2:])
    assert timo == pytest.approx(sol[-2], rel=1e-10)
    shear = force * length / (KAPPA * G_PA * A_M2)
    share = shear / bt.cantilever_tip_deflection_m(length, E_PA, I_M4, force_n=force, shear_modulus_pa=G_PA,
                                                   area_m2=A_M2, shear_coefficient=KAPPA)
    assert share == pytest.approx(1 / (1 + KAPPA * G_PA * A_M2 * length**2 / (3 * ei)), rel=1e-12)
    assert share > 0.02  # L/h = 5: shear adds ~3 % under a tip force


# ----------------------------------------------------------------------------
# input checks
# ----------------------------------------------------------------------------


def test_input_errors():
    with pytest.raises(BeamTheoryError, match="length_m"):
        bt.cantilever_frequencies_eb_hz(E_PA, RHO, A_M2, I_M4, -1.0)
    with pytest.raises(BeamTheoryError, match="n_modes"):
        bt.cantilever_beta_l(0)
    with pytest.raises(BeamTheoryError, match="together"):
        bt.cantilever_tip_deflection_m(L1_M, E_PA, I_M4, force_n=1.0, shear_modulus_pa=G_PA)
    with pytest.raises(BeamTheoryError, match="boundary"):
        bt.timoshenko_fe_frequencies_hz(E_PA, G_PA, RHO, A_M2, I_M4, KAPPA, L1_M, boundary="pinned")
    with pytest.raises(BeamTheoryError, match="poisson_ratio"):
        bt.rectangle_shear_coefficient(0.6)
    assert issubclass(BeamTheoryError, ValueError)
