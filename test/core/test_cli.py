"""The dexgrip command: one-line errors, non-zero exits, the memory tool."""

import json
import subprocess
import sys

import pytest

from dexgrip_ros.cli import main
from dexgrip_ros.memory import LastObject, MaterialRecord, MemoryStore


def run(*args):
    return subprocess.run([sys.executable, "-m", "dexgrip_ros.cli", *args],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("args", [
    ["frobnicate"], ["memory", "--bogus", "list"], ["memory", "list", "--nope"], [],
    ["experiment", "no-such-experiment"],
    ["experiment", "liftoff", "--mass", "0.2,heavy"],
    ["experiment", "liftoff", "--mass", "9"],
    ["experiment", "liftoff", "--material", "plastic,unobtainium", "--mass", "0.2"],
    ["experiment", "liftoff", "--material", "silk", "--mass", "2"],   # beyond the grip limit
])
def test_usage_errors_are_one_line(args):
    proc = run(*args)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "Traceback" not in proc.stderr


def test_help_lists_commands():
    proc = run("--help")
    assert proc.returncode == 0
    for word in ("memory", "experiment", "bench"):
        assert word in proc.stdout


def test_memory_list_show_export_import(tmp_path, capsys):
    db = tmp_path / "m.sqlite3"
    with MemoryStore(db) as store:
        store.update(MaterialRecord("suede", 350.0, 1.1, 0.9))
        store.set_last_object(LastObject("glove", "suede", 1.1, 1.2, 0.5))
    assert main(["memory", "--database", str(db), "list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [r["material"] for r in listed["materials"]] == ["suede"]
    assert main(["memory", "--database", str(db), "show", "suede"]) == 0
    assert "friction 0.900" in capsys.readouterr().out
    assert main(["memory", "--database", str(db), "show", "glass"]) == 2
    assert "not in memory" in capsys.readouterr().err
    out = tmp_path / "export.json"
    assert main(["memory", "--database", str(db), "export", str(out)]) == 0
    db2 = tmp_path / "m2.sqlite3"
    assert main(["memory", "--database", str(db2), "import", str(out)]) == 0
    with MemoryStore(db2) as store:
        assert store.lookup("suede").friction == 0.9
        assert store.last_object().visual_id == "glove"


def test_memory_errors_are_one_line(tmp_path):
    missing = run("memory", "--database", str(tmp_path / "none.sqlite3"), "list")
    assert missing.returncode == 2 and "no memory database" in missing.stderr
    corrupt = tmp_path / "bad.sqlite3"
    corrupt.write_bytes(b"x" * 4096)
    proc = run("memory", "--database", str(corrupt), "list")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "refusing to overwrite" in proc.stderr
    nofile = run("memory", "--database", str(tmp_path / "n.sqlite3"), "import", "/no/such.json")
    assert nofile.returncode == 2 and "no such file" in nofile.stderr
    assert not (tmp_path / "n.sqlite3").exists()
