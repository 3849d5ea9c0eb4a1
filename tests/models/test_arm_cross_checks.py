"""Cross-checks between independent models of the flexible arm.

* FFRF (netgen tetrahedra, Craig-Bampton) vs geometrically exact 2D beams on the
  elastic link deflection during the forced phase.
* Time domain vs linear eigen-analysis: the elastic ringing after the torque
  cut-off rings at the free-joint eigenfrequency.
"""

import numpy as np
import pytest

from flexmbs.app.arm import ringing_after_cutoff_m, simulate_arm_pair
from flexmbs.app import metrics as mt
from flexmbs.models.arm_flexible import arm_eigenfrequencies_hz
from flexmbs.models.parameters import load_parameter_set
from flexmbs.models.solver import solver_settings


@pytest.fixture(scope="module")
def params():
    return load_parameter_set("arm_ti6al4v")


def test_ffrf_matches_beam_reference_on_elastic_deflection(params):
    """Peak link deflection over [0, 1] s within 3 %, and the deflection histories agree.

    Tolerance: beam with 8 elements/link is 0.39 % soft statically (-1/(4 n^2)); the
    7.5 mm tetrahedral mesh is about 0.4 % stiff in frequency (0.8 % in stiffness);
    the Craig-Bampton basis is static-exact at the joints. 3 % leaves room for the
    different joint/interface kinematics (face average vs beam node).
    """
    settings = solver_settings()
    beam = simulate_arm_pair(params, family="beam", settings=settings, end_time_s=1.0)
    ffrf = simulate_arm_pair(params, n_modes=2, interface="craig_bampton", settings=settings, end_time_s=1.0,
                             rigid=beam.rigid)
    d_b = beam.flexible.signals["link_deflection_m"]
    d_f = ffrf.flexible.signals["link_deflection_m"]
    assert d_b.shape == d_f.shape
    for j in range(2):
        peak_b, peak_f = np.max(np.abs(d_b[:, j])), np.max(np.abs(d_f[:, j]))
        assert peak_b > 1e-6  # the links do deflect: the check is not vacuous
        assert peak_f == pytest.approx(peak_b, rel=0.03)
        rel_rms = np.sqrt(np.mean((d_f[:, j] - d_b[:, j]) ** 2)) / np.sqrt(np.mean(d_b[:, j] ** 2))
        assert rel_rms < 0.05


def test_ringing_after_cutoff_is_at_the_free_joint_eigenfrequency(params):
    """The free decay after t_off rings at the linear free-joint frequency (1 clamped-free mode/link).

    At h = 5e-5 s the generalized-alpha period error is about (omega h)^2 / 12 = 0.1 %; the
    0.2 s FFT window has 5 Hz bins, the interpolated peak is good to about 0.2 bins (1 Hz).
    So 1 % of 626 Hz covers both. At the default h = 2e-4 s the ringing is 5 % low (period
    elongation, (omega h)^2/12 = 5 %): a step-size effect the study reports.
    """
    f_eig = arm_eigenfrequencies_hz(params, n_modes=1, interface="clamped_free", joints="free", n_values=2)
    pair = simulate_arm_pair(params, n_modes=1, settings=solver_settings(step_s=5e-5), end_time_s=3.2)
    t = pair.flexible.signals["time_s"]
    tw, ring = ringing_after_cutoff_m(t, pair.flexible.signals["link_deflection_m"], 3.0, 0.2)
    spec = mt.fft_amplitude_spectrum(tw, ring[:, 0], float(tw[0]), float(tw[-1]))
    keep = spec.freq_hz > 50
    peaks = mt.find_peaks_hz(spec.freq_hz[keep], spec.amplitude[keep], n=1)
    assert peaks.freq_hz[0] == pytest.approx(f_eig[0], rel=0.01)
