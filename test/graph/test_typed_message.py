"""Our own message types cross a process boundary (the interface build works)."""

import subprocess
import sys

from dexgrip_interfaces.msg import TaxelArray

PUBLISHER = r"""
import sys, time, rclpy
from dexgrip_interfaces.msg import TaxelArray
rclpy.init()
node = rclpy.create_node("taxel_publisher")
pub = node.create_publisher(TaxelArray, "taxels_test", 10)
msg = TaxelArray(digit="thumb", rows=3, cols=19, pitch_m=1e-3, sample_period_s=1e-3,
                 num_samples=1)
msg.normal_n = [0.01 * i for i in range(57)]
msg.shear_x_n = [0.0] * 57
msg.shear_y_n = [-0.001 * i for i in range(57)]
deadline = time.monotonic() + 30
while time.monotonic() < deadline:
    pub.publish(msg)
    rclpy.spin_once(node, timeout_sec=0.05)
"""


def test_taxel_array_between_processes(graph):
    received = []
    graph.node.create_subscription(TaxelArray, "taxels_test", received.append, 10)
    proc = subprocess.Popen([sys.executable, "-c", PUBLISHER])
    try:
        assert graph.spin_until(lambda: bool(received), timeout=20), "no TaxelArray arrived"
    finally:
        proc.kill()
        proc.wait()
    msg = received[0]
    assert (msg.digit, msg.rows, msg.cols) == ("thumb", 3, 19)
    assert len(msg.normal_n) == 57 and abs(msg.normal_n[10] - 0.1) < 1e-6
    assert abs(msg.shear_y_n[3] + 0.003) < 1e-9 and msg.shear_x_n[3] == 0.0
