"""``dexgrip bench starts``: consecutive multi-process starts, hangs and failures counted."""

from __future__ import annotations

import json
import subprocess
import sys

from dexgrip_ros.graph.bench import START_GOAL, bench_starts, leftover_processes


def test_two_lift_graph_starts_each_run_a_goal_and_leave_no_process(capfd):
    # capfd: the EventsExecutor enables faulthandler, which needs a real stderr
    from dexgrip_ros.cli import main

    assert main(["bench", "starts", "--graph", "lift", "--starts", "2", "--json"]) == 0
    res = json.loads(capfd.readouterr().out)
    assert res["graph"] == "lift" and res["starts"] == 2
    assert res["clean"] == 2 and res["hangs"] == res["failed"] == 0, res["failures"]
    assert sum(res["outcomes"].values()) == 2 and "aborted" not in res["outcomes"]
    assert res["goal_ticks"]["median"] > 100          # the whole goal ran, not a few ticks
    assert res["goal"] == {"target_height_m": START_GOAL[0], "hold_duration_s": START_GOAL[1]}
    assert 0 < res["startup_s"]["median"] <= res["startup_s"]["max"] < res["ready_timeout_s"]
    assert res["shutdown_s"]["max"] > 0
    assert leftover_processes() == []


def test_a_start_that_does_not_come_up_in_time_is_a_hang_with_one_line(tmp_path):
    res = bench_starts(starts=1, graph="lift", ready_timeout=0.05, log_dir=tmp_path)
    assert res["clean"] == 0 and res["hangs"] == 1 and res["failed"] == 0
    (f,) = res["failures"]
    assert f["kind"] == "hang" and "not ready after 0.05 s" in f["error"], f
    assert "\n" not in f["error"]
    assert f["logs"] == str(tmp_path / "start-0")      # the failed start's logs are kept
    assert leftover_processes() == []                 # stopped although it never came up


def test_leftover_processes_names_a_child_and_anything_in_its_session():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                             start_new_session=True)
    # a grandchild in the child's session, its parent gone: not our child any more
    orphan = subprocess.run(
        [sys.executable, "-c", "import os, subprocess, sys; os.setsid(); print(subprocess.Popen("
         "[sys.executable, '-c', 'import time; time.sleep(60)'], "
         "stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).pid)"],
        capture_output=True, text=True, check=True)
    grandchild = int(orphan.stdout)
    try:
        sid = int(open(f"/proc/{grandchild}/stat").read().rsplit(")", 1)[1].split()[3])
        left = leftover_processes([sid])
        assert any(f"pid {child.pid}," in x for x in left), left
        assert any(f"pid {grandchild}," in x for x in left), left
        assert not any(f"pid {grandchild}," in x for x in leftover_processes())
    finally:
        child.kill()
        child.wait()
        subprocess.run(["kill", str(grandchild)], check=False)
    assert not any(f"pid {child.pid}," in x for x in leftover_processes())
