"""The installed layout: what ros2cli and a second `make setup` rely on."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PREFIX = Path(sys.prefix)


def test_node_executables_where_ros2_run_looks():
    libdir = PREFIX / "lib" / "dexgrip_ros"
    for name in ("memory_node", "sim_node", "afferent_node", "recorder_node"):
        exe = libdir / name
        assert exe.is_file() and os.access(exe, os.X_OK), exe
        lines = exe.read_text().splitlines()
        assert lines[0] == f"#!{sys.executable}", (exe, lines[0])   # this venv's Python
        assert f"from dexgrip_ros.{name} import main" in lines, (exe, lines)


def test_ament_index_lists_both_packages():
    from ament_index_python.packages import get_package_share_directory, get_packages_with_prefixes

    packages = get_packages_with_prefixes()
    assert {"dexgrip_ros", "dexgrip_interfaces"} <= set(packages)
    share = Path(get_package_share_directory("dexgrip_ros"))
    assert (share / "package.xml").is_file()


def test_interfaces_import():
    import dexgrip_interfaces.action
    import dexgrip_interfaces.msg
    import dexgrip_interfaces.srv

    assert dexgrip_interfaces.action.Lift.Goal().target_height_m == 0.0
    assert dexgrip_interfaces.msg.AfferentSpikes.FA_II == 2


@pytest.mark.skipif(not (ROOT / ".venv").is_dir() or Path(sys.prefix) != ROOT / ".venv",
                    reason="only meaningful inside the project's own .venv")
def test_second_setup_reinstalls_nothing():
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "setup_env.py")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines() == ["[setup] ready"], proc.stdout
