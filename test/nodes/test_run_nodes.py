"""The Jazzy main() idiom (nodeutil.run_nodes) at the edges of a process's life."""

import pytest
import rclpy

from dexgrip_ros.nodeutil import run_nodes


def test_a_stop_signal_while_a_node_is_built_is_a_clean_exit(capfd):
    """SIGTERM at start-up shuts the context down under a constructor (a launcher stopping
    a slow-starting graph); rclpy then raises from it: exit 0 and no traceback."""
    def slow_node():
        rclpy.try_shutdown()       # what rclpy's signal handler does
        raise ValueError("Failed to create action server: rcl node's context is invalid")

    assert run_nodes([slow_node], ["test"]) == 0
    assert "Traceback" not in capfd.readouterr().err


def test_a_real_bug_at_start_up_is_not_hidden():
    def broken():
        raise ValueError("a bug")

    with pytest.raises(ValueError, match="a bug"):
        run_nodes([broken], ["test"])
    assert not rclpy.ok()          # the context was shut down on the way out
