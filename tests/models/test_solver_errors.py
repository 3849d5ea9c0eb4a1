"""A step that diverges ends in one clear SolveError line, not NaN results."""

import pytest

from flexmbs.app.simulate import arm_scenario, simulate
from flexmbs.models.arm import build_arm
from flexmbs.models.base import ModelError
from flexmbs.models.parameters import load_parameter_set
from flexmbs.models.solver import SolveError, solver_settings


def test_explicit_step_beyond_stability_raises_one_line():
    """RK44 is stable for h < 2.8/omega_max; the links' modes (hundreds of Hz and up) break h = 2 ms."""
    p = load_parameter_set("arm_ti6al4v")
    model = build_arm(p, flexible=True, n_modes=2)
    with pytest.raises(SolveError) as err:
        simulate(model, arm_scenario(p, 0.5), solver_settings(method="rk44", step_s=2e-3))
    msg = str(err.value)
    assert "\n" not in msg and "smaller step" in msg


@pytest.mark.parametrize("change", [{"step_s": 0.0}, {"step_s": -1e-3}, {"method": "euler"}, {"stepsize": 1e-3}])
def test_bad_solver_settings_are_refused(change):
    with pytest.raises(ModelError):
        solver_settings(**change)
