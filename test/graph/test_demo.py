"""`make demo` works: one closed-loop lift of an unknown object through the graph, scored
from the simulator's truth, summarised and plotted."""

import re
import subprocess
import sys


def test_demo_lifts_and_plots(tmp_path, check_png):
    png = tmp_path / "lift.png"
    proc = subprocess.run([sys.executable, "-m", "dexgrip_ros.demo", "--plot", str(png)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert "material unknown to vision" in out
    assert re.search(r"released: outcome released", out), out
    height = float(re.search(r"lift height ([\d.]+) mm", out).group(1))
    assert height > 15.0
    weight = re.search(r"weight measured in the hold ([\d.]+) N \(true ([\d.]+) N\)", out)
    assert abs(float(weight.group(1)) - float(weight.group(2))) < 0.15 * float(weight.group(2))
    assert "hold safety margin" in out and "friction estimated" in out
    check_png(png, 900, 1200, min_ink=0.05)   # 9 x 12 in at 100 dpi
