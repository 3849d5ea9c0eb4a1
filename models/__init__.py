"""flexmbs.models: everything that builds Exudyn systems, and the parameter sets.

    from flexmbs.models import build_arm, load_parameter_set
    from flexmbs.models import build_colour_unit, load_colour_unit_params
"""

from flexmbs.models.arm import build_arm
from flexmbs.models.arm_common import ArmOptions
from flexmbs.models.colour_unit import build_colour_unit, load_colour_unit_params
from flexmbs.models.parameters import ParameterError, ParameterSet, load_parameter_set

__all__ = ["build_arm", "ArmOptions", "load_parameter_set", "ParameterSet", "ParameterError", "build_colour_unit",
           "load_colour_unit_params"]
