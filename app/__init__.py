"""flexmbs.app: everything above Exudyn (simulation, metrics, analysis, plots, report, CLI).

The short API::

    from flexmbs.app import simulate, arm_scenario, solver_settings
"""

from flexmbs.app.simulate import Result, Scenario, arm_scenario, simulate
from flexmbs.models.solver import solver_settings

__all__ = ["simulate", "Result", "Scenario", "arm_scenario", "solver_settings"]
