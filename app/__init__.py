"""flexmbs.app: everything above Exudyn (simulation, metrics, analysis, plots, report, CLI).

The short API::

    from flexmbs.app import simulate, arm_scenario, solver_settings
    from flexmbs.app import unit_modes, unit_frf, print_run      # the colour unit
"""

from flexmbs.app.simulate import Result, Scenario, arm_scenario, simulate
from flexmbs.models.solver import solver_settings
from flexmbs.app.colour_unit import print_run, unit_frf, unit_modes  # noqa: E402 - after simulate (it uses it)

__all__ = ["simulate", "Result", "Scenario", "arm_scenario", "solver_settings", "unit_modes", "unit_frf", "print_run"]
