"""afferent_node refuses parameters the float32 model cannot honour (issue 12)."""

import pytest
from rclpy.parameter import Parameter

from dexgrip_ros.afferent_node import AfferentNode
from dexgrip_ros.afferents.params import PARAM_MAX, AfferentParams
from dexgrip_ros.errors import UserError


@pytest.mark.parametrize("name, value", [("FA_II.gain", 1e308), ("SA_I.threshold", 1e39),
                                         ("FA_I.gain", PARAM_MAX * 10)])
def test_overflowing_values_are_refused_at_run_time_and_at_start(ros, name, value):
    node = ros.add(AfferentNode(context=ros.context))
    before = node.get_parameter(name).value
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and "at most" in result.reason
    assert node.get_parameter(name).value == before
    with pytest.raises(UserError, match="at most"):
        AfferentNode(context=ros.context, parameter_overrides=[Parameter(name, value=value)])


def test_the_largest_default_is_well_inside_the_bound():
    params = AfferentParams()
    assert max(params.by_code(c).gain for c in range(4)) * 100 < PARAM_MAX
