"""A full disk and read-only storage under memory_node's database and recorder_node's bag.

A tiny tmpfs is mounted for each test (root is needed: root bypasses
permission bits, so chmod would test nothing; where mounting is refused the
tests skip, saying so). Specified outcomes:

- memory_node, disk full: each update that cannot be written fails with one
  line ("the disk is full; nothing was written"), lookups keep being served,
  and once space is back every acknowledged update is in the file (checked by
  a new memory_node after a restart);
- memory_node on a read-only filesystem: the node (a writer) refuses to start
  with one line and leaves the file as it was;
- recorder_node, disk full: one line saying so, the recorder stops (exit 1,
  no traceback), and its bag, copied where there is space, is readable to its
  last chunk after ``dexgrip bag repair``.
"""

from __future__ import annotations

import errno
import shutil
import signal
import subprocess
from pathlib import Path

import pytest
from dexgrip_interfaces.msg import MaterialRecord as MaterialRecordMsg
from dexgrip_interfaces.srv import LookupMaterial, UpdateMaterial

from .conftest import start_lift

MEMORY = "dexgrip_ros.memory_node"


@pytest.fixture
def tiny_fs(tmp_path):
    """Mount a tmpfs of ``size`` KiB at a fresh directory; returns a mounter."""
    mounted: list[Path] = []

    def mount(size_kib: int) -> Path:
        where = tmp_path / f"fs{len(mounted)}"
        where.mkdir()
        proc = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kib}k", "tmpfs",
                               str(where)], capture_output=True, text=True)
        if proc.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here ({proc.stderr.strip() or 'not root'}): "
                        "the full-disk and read-only cases need one")
        mounted.append(where)
        return where

    yield mount
    for where in reversed(mounted):
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def fill(directory: Path) -> Path:
    """Write zeros to ``directory/filler`` until the filesystem is full."""
    filler = directory / "filler"
    with open(filler, "wb", buffering=0) as f:
        block = bytes(4096)
        try:
            while True:
                f.write(block)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC, exc
    return filler


def observation(material: str, friction: float = 0.5) -> UpdateMaterial.Request:
    return UpdateMaterial.Request(observed=MaterialRecordMsg(
        material=material, friction=friction, density_kg_m3=400.0, force_ratio=1.0 / friction))


class Memory:
    """A memory_node process and the updates it acknowledged."""

    def __init__(self, graph, db: Path) -> None:
        self.graph = graph
        self.proc = graph.start(MEMORY, "--ros-args", "-p", f"database:={db}")
        self.update = graph.node.create_client(UpdateMaterial, "memory/update_material")
        self.lookup_client = graph.node.create_client(LookupMaterial, "memory/lookup_material")
        self.acked: dict[str, MaterialRecordMsg] = {}
        self.failures: list[str] = []

    def send(self, material: str, friction: float = 0.5) -> bool:
        res = self.graph.call_once(self.update, observation(material, friction))
        if res.success:
            self.acked[material] = res.record
        else:
            self.failures.append(res.message)
        return res.success

    def lookup(self, material: str):
        return self.graph.call(self.lookup_client, LookupMaterial.Request(material=material))

    def check_acked(self) -> None:
        for name, rec in self.acked.items():
            found = self.lookup(name)
            assert found.found, f"acknowledged update of {name} lost"
            assert (found.record.lift_count, found.record.friction) == \
                (rec.lift_count, rec.friction), name


def test_memory_on_a_full_disk_fails_updates_in_one_line_and_loses_nothing(graph, tiny_fs):
    disk = tiny_fs(512)
    db = disk / "memory.sqlite3"
    mem = Memory(graph, db)
    assert not mem.lookup("none").found                 # the node is up
    for i in range(5):
        assert mem.send("suede", 0.5 + 0.01 * i), mem.failures
    filler = fill(disk)
    # new materials grow the file: one of them soon needs a page the disk has not got
    for i in range(300):
        if not mem.send(f"material_{i:03d}_" + "x" * 100):
            break
    assert mem.failures, "the disk never filled"
    for line in mem.failures:
        assert line == f"memory database {db}: the disk is full; nothing was written", line
    assert mem.lookup("suede").found                    # reads are still served
    mem.check_acked()
    assert mem.proc.proc.poll() is None, mem.proc.output()
    filler.unlink()                                     # space is back: writes work again
    assert mem.send("suede", 0.7), mem.failures
    assert mem.proc.stop(signal.SIGINT) == 0, mem.proc.output()
    assert "Traceback" not in mem.proc.output()
    again = Memory(graph, db)                           # every acknowledged update is in the file
    again.acked = mem.acked
    again.check_acked()


def test_memory_on_a_read_only_filesystem_refuses_to_serve_in_one_line(graph, tiny_fs):
    # (remounting read-only under a running node is refused by the kernel while
    # SQLite holds its files open for writing: EBUSY; so the file goes read-only
    # between two runs)
    disk = tiny_fs(1024)
    db = disk / "memory.sqlite3"
    mem = Memory(graph, db)
    # the node is up and matched (a lookup is sent again until answered; the first update
    # is sent once, and one sent before its service matched both ways was lost in CI)
    assert not mem.lookup("none").found
    for i in range(3):
        assert mem.send("suede", 0.5 + 0.01 * i), mem.failures
    assert mem.proc.stop(signal.SIGINT) == 0, mem.proc.output()
    subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
    late = graph.start(MEMORY, "--ros-args", "-p", f"database:={db}")
    assert late.proc.wait(30) == 1, late.output()
    errors = [ln for ln in late.output().splitlines() if "error" in ln.lower()]
    assert len(errors) == 1 and "Read-only file system" in errors[0] and str(disk) in errors[0], \
        late.output()
    assert "Traceback" not in late.output()
    subprocess.run(["mount", "-o", "remount,rw", str(disk)], check=True)
    again = Memory(graph, db)                  # the file was left as it was
    again.acked = mem.acked
    again.check_acked()


def test_recorder_on_a_full_disk_stops_in_one_line_and_its_bag_repairs(graph, short_lease,
                                                                       tiny_fs, tmp_path,
                                                                       capsys):
    from dexgrip_ros.cli import main as dexgrip

    from .test_signals import recorded_ticks

    disk = tiny_fs(256)
    bag = disk / "bag"
    recorder = graph.start("dexgrip_ros.recorder_node", "--ros-args", "-p", f"output:={bag}",
                           "-p", "compression:=none", "-p", "chunk_size:=8192",
                           "-p", "flush_period_s:=0.1")
    lift = start_lift(graph)
    taxels = "/tactile/thumb/taxels"
    assert graph.spin_until(lambda: any(
        ep.node_name == "recorder_node"
        for ep in graph.node.get_subscriptions_info_by_topic(taxels)), 30), recorder.output()
    ticks = 0
    while recorder.proc.poll() is None and ticks < 400:   # 256 KiB hold ~40 ticks
        lift.run(ticks + 10)
        ticks += 10
        graph.spin_until(lambda: False, 0.2)
    assert recorder.proc.wait(20) == 1, recorder.output()
    out = recorder.output()
    assert "Traceback" not in out, out
    errors = [ln for ln in out.splitlines() if "error" in ln.lower()]
    assert len(errors) == 1 and "disk is full" in errors[0] and str(bag) in errors[0], out
    copy = tmp_path / "bag_copy"
    shutil.copytree(bag, copy)
    capsys.readouterr()
    assert dexgrip(["bag", "repair", str(copy)]) == 0, capsys.readouterr().err
    got = recorded_ticks(copy, taxels)
    assert len(got) >= 5 and got == list(range(len(got))), got   # to its last chunk, in order
