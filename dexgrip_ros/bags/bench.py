"""``dexgrip bench record``: whether the recorder keeps up with the default graph.

Starts the default graph free-running at ``real_time_factor`` (sim_node and
afferent_node, every parameter at its default) and a recorder_node, each in
its own process, records for ``duration_s`` wall seconds, stops the recorder
with SIGINT (a complete bag), and reports from the bag:

- dropped messages on the reliable streams: each digit's taxel ticks must
  run without a gap (``tick`` of the last minus the first, plus one, minus the
  count), and every taxel message between the first and the last recorded
  spike message must have its spike message (same stamp);
- the bag's size per simulated second (sim time from ``/clock``);
- the recorder's CPU share (user + system time over wall time, from
  ``/proc/<pid>/stat``, measured while it records), the simulator's beside it,
  and the real-time factor the simulator reached.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from dexgrip_ros.errors import UserError

TAXEL_TYPE = "dexgrip_interfaces/msg/TaxelArray"
SPIKE_TYPE = "dexgrip_interfaces/msg/AfferentSpikes"


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _start(module: str, *args: str, log: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", module, "--ros-args", *args,
                             "--log-level", "warn"], stdout=open(log, "wb"),  # noqa: SIM115
                            stderr=subprocess.STDOUT)


def _stop(proc: subprocess.Popen, timeout: float = 20.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def recorder_params(bag: Path) -> list[str]:
    """recorder_node's ``-p output:=...`` for ``bag``.

    A YAML (JSON) string, as ``dexgrip record`` passes it: ``2026`` stays a path, not
    an integer, ``a #b`` keeps its ``#b``.
    """
    return ["-p", f"output:={json.dumps(str(bag))}"]


def bench_record(duration_s: float = 60.0, real_time_factor: float = 1.0,
                 warmup_s: float = 5.0, out_dir: Path | None = None) -> dict[str, Any]:
    """Record the free-running default graph; counts, drops, MB per sim second, CPU shares."""
    if not 1.0 <= duration_s <= 3600.0:
        raise UserError(f"--duration must be in [1, 3600] s, got {duration_s:g}")
    if not 0.1 <= real_time_factor <= 100.0:
        raise UserError(f"--real-time-factor must be in [0.1, 100], got {real_time_factor:g}")
    work = Path(out_dir) if out_dir else Path(tempfile.mkdtemp(prefix="dexgrip-bench-record-"))
    try:
        work.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a file in the way, no permission
        raise UserError(f"--keep '{work}': cannot make that directory "
                        f"({exc.strerror or type(exc).__name__})") from None
    bag = work / "bag"
    if bag.exists():
        raise UserError(f"'{bag}' already exists")
    procs = []
    try:
        procs.append(_start("dexgrip_ros.afferent_node", log=work / "afferent.log"))
        rec = _start("dexgrip_ros.recorder_node", *recorder_params(bag),
                     log=work / "recorder.log")
        procs.append(rec)
        time.sleep(warmup_s)  # the afferent model's JIT cache and the recorder are ready
        sim_t0 = time.monotonic()
        sim = _start("dexgrip_ros.sim_node", "-p", f"real_time_factor:={real_time_factor}",
                     log=work / "sim.log")
        procs.append(sim)
        time.sleep(warmup_s)  # discovery: every topic subscribed before measuring
        wall0, rec0, sim0 = time.monotonic(), _cpu_s(rec.pid), _cpu_s(sim.pid)
        time.sleep(duration_s)
        wall = time.monotonic() - wall0
        rec_cpu, sim_cpu = _cpu_s(rec.pid) - rec0, _cpu_s(sim.pid) - sim0
        _stop(sim)
        sim_wall = time.monotonic() - sim_t0  # its start-up included: a lower bound
        time.sleep(3.0)  # the tail (the afferent node may lag a second) reaches the recorder
        if _stop(rec) != 0:
            raise UserError(f"the recorder failed: see {work / 'recorder.log'}")
    finally:
        for proc in procs:
            _stop(proc)
    result = {**analyse(bag), "wall_s": wall, "real_time_factor_asked": real_time_factor,
              "recorder_cpu_share": rec_cpu / wall, "sim_cpu_share": sim_cpu / wall,
              "sim_wall_s": sim_wall,
              "bag": str(bag) if out_dir else None}
    if not out_dir:  # tens of MB: kept only where asked
        shutil.rmtree(work, ignore_errors=True)
    return result


def analyse(bag_path: Path) -> dict[str, Any]:
    """Drops on the tactile streams, size per simulated second, per-topic counts."""
    from dexgrip_interfaces.msg import AfferentSpikes, TaxelArray
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock

    from dexgrip_ros.bags.reader import info, open_bag

    summary = info(bag_path)
    counts = {t["name"]: t["count"] for t in summary["topics"]}
    types = {t["name"]: t["type"] for t in summary["topics"]}
    kinds = {TAXEL_TYPE: TaxelArray, SPIKE_TYPE: AfferentSpikes}
    ticks: dict[str, list[int]] = {}
    stamps: dict[str, list[int]] = {}
    clock: list[float] = []
    with open_bag(bag_path) as bag:
        streams = [t for t, ty in types.items() if ty in kinds]
        for topic, _log, _pub, data in bag.messages(streams + ["/clock"]):
            if topic == "/clock":
                c = deserialize_message(data, Clock).clock
                clock.append(c.sec + c.nanosec * 1e-9)
                continue
            msg = deserialize_message(data, kinds[types[topic]])
            stamps.setdefault(topic, []).append(msg.header.stamp.sec * 1_000_000_000
                                                + msg.header.stamp.nanosec)
            if types[topic] == TAXEL_TYPE:
                ticks.setdefault(topic, []).append(int(msg.tick))
    drops = {}
    for topic, seq in ticks.items():
        drops[topic] = (max(seq) - min(seq) + 1) - len(seq)
        spikes = topic.replace("/taxels", "/spikes")
        if spikes in stamps:  # one spike message per taxel message, same stamp
            got = set(stamps[spikes])
            lo, hi = min(got), max(got)
            drops[spikes] = sum(1 for t in stamps[topic] if lo <= t <= hi and t not in got)
    sim_s = (max(clock) - min(clock)) if clock else 0.0
    return {"topics": counts, "dropped": drops, "sim_s": sim_s,
            "bag_bytes": summary["size_bytes"],
            "mb_per_sim_s": summary["size_bytes"] / 1e6 / sim_s if sim_s else None,
            "uncompressed_mb_per_sim_s": (summary["uncompressed_bytes"] / 1e6 / sim_s
                                          if sim_s else None),
            "message_count": summary["message_count"]}
