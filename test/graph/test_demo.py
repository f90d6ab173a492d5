"""`make demo` works: the scripted lift through the graph lifts, measures and plots."""

import re
import subprocess
import sys


def test_demo_lifts_and_plots(tmp_path, check_png):
    png = tmp_path / "lift.png"
    proc = subprocess.run([sys.executable, "-m", "dexgrip_ros.demo", "--plot", str(png)],
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    height = float(re.search(r"lift height ([\d.]+) mm", proc.stdout).group(1))
    weight = re.search(r"weight measured in the hold ([\d.]+) N \(true ([\d.]+) N\)",
                       proc.stdout)
    assert height > 15.0
    assert abs(float(weight.group(1)) - float(weight.group(2))) < 0.1 * float(weight.group(2))
    assert "short-term memory holds wood_block" in proc.stdout
    # scoring reads the ground truth: the scripted lift's loading phase slips at the rim
    share = float(re.search(r"peak slipping share ([\d.]+)", proc.stdout).group(1))
    assert 0.0 < share <= 1.0
    check_png(png, 900, 1000, min_ink=0.05)   # 9 x 10 in at 100 dpi
