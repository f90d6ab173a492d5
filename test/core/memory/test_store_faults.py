"""Memory core under faults and hostile files (issue 12's findings, each a regression test)."""

import json
import os
import sqlite3
import stat
import threading

import pytest

from dexgrip_ros.errors import UserError
from dexgrip_ros.memory import LastObject, MaterialRecord, MemoryDatabaseError, MemoryStore
from dexgrip_ros.memory.store import MAX_LIFT_COUNT, MAX_STAMP_S, MemoryBusyError


def obs(material="wood", density=700.0, ratio=2.0, friction=0.5, **kw):
    return MaterialRecord(material, density, ratio, friction, **kw)


def test_a_held_write_lock_is_a_clear_error_not_a_crash(tmp_path, monkeypatch):
    """Another connection holds the write lock past the timeout: UserError, store usable."""
    monkeypatch.setattr("dexgrip_ros.memory.store.BUSY_TIMEOUT_S", 0.2)
    path = tmp_path / "m.sqlite3"
    with MemoryStore(path) as store:
        store.update(obs())
        other = sqlite3.connect(path, isolation_level=None)
        other.execute("BEGIN IMMEDIATE")            # the write lock, held
        try:
            with pytest.raises(MemoryBusyError, match="locked by another process"):
                store.update(obs(friction=0.9))
            with pytest.raises(MemoryBusyError, match="locked"):
                store.set_last_object(LastObject("cup", "wood", 2.0, 2.0, 1.0))
            assert store.lookup("wood").lift_count == 1      # reads still work (WAL)
        finally:
            other.execute("ROLLBACK")
            other.close()
        assert store.update(obs(friction=0.9)).lift_count == 2  # and writes again


def test_a_second_serving_store_on_one_file_is_refused(tmp_path):
    path = tmp_path / "m.sqlite3"
    with MemoryStore(path, exclusive=True):
        with pytest.raises(MemoryDatabaseError, match=f"already served by process {os.getpid()}"):
            MemoryStore(path, exclusive=True)
        with MemoryStore(path) as reader:          # a non-serving user (the CLI) may read
            assert reader.materials() == []
    with MemoryStore(path, exclusive=True):        # the lock goes with its holder
        pass


def test_the_lock_is_released_when_its_holder_dies(tmp_path):
    import subprocess
    import sys
    path = tmp_path / "m.sqlite3"
    code = ("import sys, time; from dexgrip_ros.memory import MemoryStore; "
            f"s = MemoryStore({str(path)!r}, exclusive=True); print('ok', flush=True); "
            "time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ok"
        with pytest.raises(MemoryDatabaseError, match="already served"):
            MemoryStore(path, exclusive=True)
    finally:
        proc.kill()
        proc.wait()
    MemoryStore(path, exclusive=True).close()


def test_an_observation_ignores_lift_count_and_last_update(tmp_path):
    """UpdateMaterial documents both as ignored: a negative stamp must not be rejected."""
    with MemoryStore(tmp_path / "m.sqlite3") as store:
        rec = store.update(obs(lift_count=7, last_update=-5.0), now=100.0)
        assert rec.lift_count == 1 and rec.last_update == 100.0


@pytest.mark.parametrize("field, value, message", [
    ("last_update", 1e300, "last_update must be at most"),
    ("last_update", float(MAX_STAMP_S) + 1, "last_update must be at most"),
    ("lift_count", MAX_LIFT_COUNT + 1, "lift_count must be at most"),
])
def test_records_outside_what_the_messages_carry_are_refused_on_import(tmp_path, field, value,
                                                                       message):
    rec = obs().to_dict()
    rec[field] = value
    doc = {"format": "dexgrip-memory", "schema_version": 1, "materials": [rec],
           "last_object": None}
    src = tmp_path / "in.json"
    src.write_text(json.dumps(doc))
    with MemoryStore(tmp_path / "m.sqlite3") as store:
        with pytest.raises(UserError, match=message):
            store.import_json(src)
        assert store.materials() == []


def test_the_largest_stamp_and_count_still_convert_to_messages(tmp_path):
    from dexgrip_ros.msgconv import record_to_msg
    rec = obs(lift_count=MAX_LIFT_COUNT, last_update=float(MAX_STAMP_S)).validated()
    msg = record_to_msg(rec)
    assert msg.lift_count == MAX_LIFT_COUNT and msg.last_update.sec == MAX_STAMP_S


def test_deeply_nested_or_non_utf8_json_is_one_line(tmp_path):
    with MemoryStore(tmp_path / "m.sqlite3") as store:
        deep = tmp_path / "deep.json"
        deep.write_text("[" * 100_000 + "]" * 100_000)
        with pytest.raises(UserError, match="nested too deeply"):
            store.import_json(deep)
        latin = tmp_path / "latin.json"
        latin.write_bytes(b'{"format": "dexgrip-memory", "x": "\xe9"}')
        with pytest.raises(UserError, match="not UTF-8"):
            store.import_json(latin)


def test_read_only_open_never_writes_a_schema(tmp_path):
    empty = tmp_path / "empty.sqlite3"
    empty.write_bytes(b"")
    with pytest.raises(MemoryDatabaseError, match="is empty"):
        MemoryStore(empty, readonly=True)
    assert empty.stat().st_size == 0
    with pytest.raises(MemoryDatabaseError, match="no memory database"):
        MemoryStore(tmp_path / "missing.sqlite3", readonly=True)
    assert not (tmp_path / "missing.sqlite3").exists()


def test_a_file_with_our_id_but_another_table_layout_is_refused(tmp_path):
    path = tmp_path / "fake.sqlite3"
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE materials (name TEXT)")
    db.execute(f"PRAGMA application_id={int.from_bytes(b'DXGM', 'big')}")
    db.execute("PRAGMA user_version=1")
    db.commit()
    db.close()
    with pytest.raises(MemoryDatabaseError, match="table layout"):
        MemoryStore(path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes through file permissions")
def test_an_unwritable_file_is_refused_at_open(tmp_path):
    path = tmp_path / "m.sqlite3"
    MemoryStore(path).close()
    path.chmod(0o444)
    with pytest.raises(MemoryDatabaseError, match="not writable"):
        MemoryStore(path)


def test_an_unwritable_directory_is_refused_at_open(tmp_path, monkeypatch):
    """WAL needs -wal and -shm files beside the database: checked at open."""
    path = tmp_path / "m.sqlite3"
    MemoryStore(path).close()
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, *a, **k: False if (
        str(p) == str(tmp_path) and mode & os.W_OK) else real_access(p, mode, *a, **k))
    with pytest.raises(MemoryDatabaseError, match="directory .* is not writable"):
        MemoryStore(path)


def test_a_new_database_is_private_to_its_user(tmp_path):
    path = tmp_path / "new" / "m.sqlite3"
    MemoryStore(path).close()
    assert stat.S_IMODE(path.stat().st_mode) == 0o600


def test_concurrent_writers_through_sqlite_lose_nothing(tmp_path):
    """Two stores (e.g. the node and `dexgrip memory import`) interleave safely."""
    path = tmp_path / "m.sqlite3"
    MemoryStore(path).close()

    def work(n):
        with MemoryStore(path) as s:
            for _ in range(n):
                s.update(obs())

    threads = [threading.Thread(target=work, args=(50,)) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    with MemoryStore(path) as s:
        assert s.lookup("wood").lift_count == 100


def test_memory_list_on_an_empty_file_is_one_line_and_leaves_it_empty(tmp_path, capsys):
    from dexgrip_ros.cli import main
    empty = tmp_path / "empty.sqlite3"
    empty.write_bytes(b"")
    assert main(["memory", "--database", str(empty), "list"]) == 2
    err = capsys.readouterr().err.strip()
    assert "is empty" in err and len(err.splitlines()) == 1
    assert empty.stat().st_size == 0
