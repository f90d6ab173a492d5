"""SQLite-backed memory of materials and of the last object.

Thesis section 4.8: the *short-term memory* holds the last object manipulated
(visual id, force ratio per digit, weight); the *long-term memory* is indexed
by material and holds density, force ratio and friction, updated after each
lift with ``new = k * old + (1 - k) * last`` (0.9 < k < 1) so that, for
visually identical materials, the memory converges to the most frequent one.

Durability: the database runs in WAL mode with ``synchronous=FULL`` and every
update is one ``BEGIN IMMEDIATE`` transaction, so an update acknowledged to a
caller survives a crash (SIGKILL) of the process. Files that are not ours are
never overwritten: a foreign SQLite file, a corrupt file, a newer schema, a
file with our id but another table layout, or one we could not write raises
:class:`MemoryDatabaseError` on open. A new file is created readable by its
user only (0600).

Concurrency: SQLite serialises writers; a write lock held by another process
for longer than :data:`BUSY_TIMEOUT_S` gives :class:`MemoryBusyError` (the
store stays usable). The memory *node* opens its file ``exclusive``: an
advisory lock on ``<file>.lock`` for as long as it serves, so a second node on
the same file refuses to start instead of applying every request twice.
Read-only users (``dexgrip memory list|show|export``) open with
``readonly=True`` and never create or change a file.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dexgrip_ros.errors import UserError, label

SCHEMA_VERSION = 1
# PRAGMA application_id marking a dexgrip memory file: "DXGM" as a big-endian int32.
APPLICATION_ID = int.from_bytes(b"DXGM", "big")
DEFAULT_MEMORY_WEIGHT = 0.95
K_MIN, K_MAX = 0.9, 1.0
#: How long a write waits for another connection's write lock (s).
BUSY_TIMEOUT_S = 10.0
#: Latest storable time stamp (s since the epoch): builtin_interfaces/Time.sec is an
#: int32, so a later time could not be served in a MaterialRecord or LastObject message.
MAX_STAMP_S = 2**31 - 1
#: Largest lift count: MaterialRecord.lift_count is a uint32.
MAX_LIFT_COUNT = 2**32 - 1

#: Column names of each table, as the schema below creates them (checked on open).
_COLUMNS = {
    "materials": ("name", "density_kg_m3", "force_ratio", "friction", "lift_count",
                  "last_update"),
    "last_object": ("slot", "visual_id", "material", "force_ratio_thumb", "force_ratio_finger",
                    "weight_n", "stamp"),
}

_SCHEMA = """
CREATE TABLE materials (
    name TEXT PRIMARY KEY CHECK (length(name) > 0),
    density_kg_m3 REAL NOT NULL CHECK (density_kg_m3 > 0),
    force_ratio REAL NOT NULL CHECK (force_ratio > 0),
    friction REAL NOT NULL CHECK (friction > 0),
    lift_count INTEGER NOT NULL CHECK (lift_count >= 0),
    last_update REAL NOT NULL
);
CREATE TABLE last_object (
    slot INTEGER PRIMARY KEY CHECK (slot = 1),
    visual_id TEXT NOT NULL,
    material TEXT NOT NULL,
    force_ratio_thumb REAL NOT NULL,
    force_ratio_finger REAL NOT NULL,
    weight_n REAL NOT NULL,
    stamp REAL NOT NULL
);
"""


class MemoryDatabaseError(UserError):
    """The database file cannot be used (corrupt, foreign, newer schema, unwritable)."""


class MemoryBusyError(UserError):
    """Another process holds the database's write lock for too long; nothing was written."""


class RecordError(UserError, ValueError):
    """A record or an observation is invalid (NaN, non-positive value, empty name)."""


def validate_memory_weight(k: float) -> float:
    """Check the §4.8 weight ``k``: a finite number with 0.9 < k < 1."""
    if not isinstance(k, (int, float)) or not math.isfinite(k) or not K_MIN < k < K_MAX:
        raise RecordError(f"memory weight k must satisfy {K_MIN} < k < {K_MAX}, got {k!r}")
    return float(k)


def blend(old: float, last: float, k: float) -> float:
    """The thesis's update rule: ``k * old + (1 - k) * last``."""
    return k * old + (1.0 - k) * last


def _positive(name: str, value: Any, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RecordError(f"{name} must be a number, got {value!r}")
    try:
        value = float(value)
    except OverflowError:                     # an int beyond the float range
        raise RecordError(f"{name} must be finite, got {value}") from None
    if not math.isfinite(value):
        raise RecordError(f"{name} must be finite, got {value}")
    if value < 0 or (value == 0 and not allow_zero):
        raise RecordError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value}")
    return value


def _stamp(name: str, value: Any) -> float:
    value = _positive(name, value, allow_zero=True)
    if value > MAX_STAMP_S:
        raise RecordError(f"{name} must be at most {MAX_STAMP_S} s (year 2038, the int32 "
                          f"seconds of builtin_interfaces/Time), got {value:g}")
    return value


def _name(field_name: str, value: Any) -> str:
    return label(value, field_name, RecordError)


@dataclass(frozen=True)
class MaterialRecord:
    """Long-term memory of one material.

    ``density_kg_m3 == 0`` in an *observation* means "not measured" (thesis
    Alg. 8 sets density to null when the two digits touch different
    materials): the stored density is then kept.
    """

    material: str
    density_kg_m3: float
    force_ratio: float
    friction: float
    lift_count: int = 0
    last_update: float = 0.0

    def validated(self, observation: bool = False) -> MaterialRecord:
        """Return a checked copy, or raise :class:`RecordError` naming the bad field.

        An *observation* (one lift's values) carries no count and no time of its
        own: ``lift_count`` and ``last_update`` are ignored (returned as 0), as
        UpdateMaterial documents.
        """
        count, stamp = (0, 0.0) if observation else (self.lift_count, self.last_update)
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise RecordError(f"lift_count must be a non-negative integer, got {count!r}")
        if count > MAX_LIFT_COUNT:
            raise RecordError(f"lift_count must be at most {MAX_LIFT_COUNT} (uint32), "
                              f"got {count}")
        return MaterialRecord(
            material=_name("material", self.material),
            density_kg_m3=_positive("density_kg_m3", self.density_kg_m3, allow_zero=observation),
            force_ratio=_positive("force_ratio", self.force_ratio),
            friction=_positive("friction", self.friction),
            lift_count=count,
            last_update=_stamp("last_update", stamp),
        )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class LastObject:
    """Short-term memory: the last object manipulated."""

    visual_id: str
    material: str
    force_ratio_thumb: float
    force_ratio_finger: float
    weight_n: float
    stamp: float = field(default=0.0)

    def validated(self) -> LastObject:
        """Return a checked copy, or raise :class:`RecordError`."""
        return LastObject(
            visual_id=_name("visual_id", self.visual_id),
            material=_name("material", self.material),
            force_ratio_thumb=_positive("force_ratio_thumb", self.force_ratio_thumb),
            force_ratio_finger=_positive("force_ratio_finger", self.force_ratio_finger),
            weight_n=_positive("weight_n", self.weight_n),
            stamp=_stamp("stamp", self.stamp),
        )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _sql_error(exc: sqlite3.Error, path: Path) -> UserError:
    """An SQLite error as the one-line error a caller reports."""
    text = str(exc)
    if isinstance(exc, sqlite3.OperationalError) and ("locked" in text or "busy" in text):
        return MemoryBusyError(f"memory database {path} is locked by another process "
                               f"(waited {BUSY_TIMEOUT_S:g} s); nothing was written")
    if "full" in text:
        return MemoryDatabaseError(f"memory database {path}: the disk is full; "
                                   "nothing was written")
    return MemoryDatabaseError(f"memory database {path}: {text}")


@contextmanager
def _transaction(db: sqlite3.Connection, path: Path) -> Iterator[None]:
    """One write transaction: taken at once (IMMEDIATE), committed or rolled back.

    SQLite errors (a lock held elsewhere, a full disk) leave nothing written and
    come out as :class:`UserError`.
    """
    try:
        db.execute("BEGIN IMMEDIATE")
    except sqlite3.Error as exc:
        raise _sql_error(exc, path) from None
    try:
        yield
        db.execute("COMMIT")
    except BaseException as exc:
        if db.in_transaction:
            db.execute("ROLLBACK")
        if isinstance(exc, sqlite3.Error):
            raise _sql_error(exc, path) from None
        raise


class MemoryStore:
    """The memory database. One instance per process; not thread-safe."""

    def __init__(self, path: str | Path, memory_weight: float = DEFAULT_MEMORY_WEIGHT,
                 exclusive: bool = False, readonly: bool = False) -> None:
        """Open (or create) the memory at ``path``.

        ``exclusive``: hold ``<path>.lock`` while open (the memory node: one server
        per file). ``readonly``: never create or change the file (inspection tools).
        """
        self.path = Path(path).expanduser()
        self.memory_weight = validate_memory_weight(memory_weight)
        self.readonly = bool(readonly)
        self._db: sqlite3.Connection | None = None
        self._lock = self._take_lock() if exclusive else None
        try:
            self._db = self._open()
        except BaseException:
            self._release_lock()
            raise

    # -- opening -----------------------------------------------------------------
    def _take_lock(self):
        """The advisory lock that makes this store the file's only server."""
        lock_path = self.path.with_name(self.path.name + ".lock")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o600)
        except OSError as exc:
            raise MemoryDatabaseError(f"cannot create lock file {lock_path}: "
                                      f"{exc.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise MemoryDatabaseError(
                f"memory database {self.path} is already served by process {holder} "
                "(one memory_node per file)") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        return fd

    def _release_lock(self) -> None:
        if self._lock is not None:
            os.close(self._lock)   # closing the descriptor releases the flock
            self._lock = None

    def _open(self) -> sqlite3.Connection:
        path = self.path
        if path.exists() and not path.is_file():
            raise MemoryDatabaseError(f"memory database {path} is not a regular file")
        fresh = not path.exists() or path.stat().st_size == 0
        if self.readonly:
            if not path.exists():
                raise MemoryDatabaseError(f"no memory database at {path}")
            if fresh:
                raise MemoryDatabaseError(f"memory database {path} is empty (no schema yet)")
        elif fresh:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                os.close(os.open(path, os.O_WRONLY | os.O_CREAT, 0o600))
            except OSError as exc:
                raise MemoryDatabaseError(f"cannot create {path}: {exc.strerror}") from None
        else:
            for what, where in (("file", path), ("directory", path.parent)):
                if not os.access(where, os.W_OK):
                    raise MemoryDatabaseError(
                        f"memory database {what} {where} is not writable (the memory needs "
                        "to write the file and its -wal/-shm files beside it)")
        try:
            if self.readonly:
                db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True,
                                     isolation_level=None, timeout=BUSY_TIMEOUT_S)
            else:
                db = sqlite3.connect(path, isolation_level=None, timeout=BUSY_TIMEOUT_S)
        except sqlite3.Error as exc:
            raise MemoryDatabaseError(f"cannot open memory database {path}: {exc}") from None
        try:
            if fresh:
                self._create(db)
            else:
                self._check(db)
            if not self.readonly:
                db.execute("PRAGMA journal_mode=WAL")
                db.execute("PRAGMA synchronous=FULL")
            db.execute("PRAGMA foreign_keys=ON")
        except MemoryDatabaseError:
            db.close()
            raise
        except sqlite3.DatabaseError as exc:
            db.close()
            raise MemoryDatabaseError(
                f"memory database {path} is corrupt or not an SQLite file ({exc}); "
                "refusing to overwrite it") from None
        return db

    def _create(self, db: sqlite3.Connection) -> None:
        with _transaction(db, self.path):  # (executescript would commit on its own)
            for statement in _SCHEMA.split(";"):
                if statement.strip():
                    db.execute(statement)
            db.execute(f"PRAGMA application_id={APPLICATION_ID}")
            db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")

    def _check(self, db: sqlite3.Connection) -> None:
        app_id = db.execute("PRAGMA application_id").fetchone()[0]
        version = db.execute("PRAGMA user_version").fetchone()[0]
        if app_id != APPLICATION_ID:
            raise MemoryDatabaseError(
                f"{self.path} is an SQLite database of another application "
                f"(application_id {app_id:#x}); refusing to use or overwrite it")
        if version > SCHEMA_VERSION:
            raise MemoryDatabaseError(
                f"{self.path} has memory schema version {version}, newer than this dexgrip "
                f"supports ({SCHEMA_VERSION}); upgrade dexgrip")
        if version < 1:
            raise MemoryDatabaseError(f"{self.path} has no valid memory schema (version {version})")
        result = db.execute("PRAGMA quick_check").fetchone()[0]
        if result != "ok":
            raise MemoryDatabaseError(f"memory database {self.path} failed its check: {result}")
        for table, columns in _COLUMNS.items():
            found = tuple(row[1] for row in db.execute(f"PRAGMA table_info({table})"))
            if found != columns:
                raise MemoryDatabaseError(
                    f"memory database {self.path} has another table layout than schema "
                    f"version {version} ({table}: {', '.join(found) or 'missing'}); "
                    "refusing to use it")

    def close(self) -> None:
        """Checkpoint the WAL, close the file, release the serving lock."""
        if self._db is not None:
            if not self.readonly:
                try:
                    self._db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
                except sqlite3.Error:
                    pass
            self._db.close()
            self._db = None
        self._release_lock()

    def _query(self, sql: str, args: tuple = ()) -> list[tuple]:
        """Run a read; SQLite errors come out as one-line UserErrors."""
        try:
            return self._db.execute(sql, args).fetchall()
        except sqlite3.Error as exc:
            raise _sql_error(exc, self.path) from None

    def __enter__(self) -> MemoryStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- long-term memory --------------------------------------------------------
    def lookup(self, material: str) -> MaterialRecord | None:
        """The record of ``material``, or None if it has never been stored."""
        rows = self._query(
            "SELECT name, density_kg_m3, force_ratio, friction, lift_count, last_update "
            "FROM materials WHERE name = ?", (_name("material", material),))
        return MaterialRecord(*rows[0]).validated() if rows else None

    def count(self) -> int:
        """How many materials the long-term memory holds."""
        return int(self._query("SELECT COUNT(*) FROM materials")[0][0])

    def materials(self) -> list[MaterialRecord]:
        """All records, sorted by material name."""
        rows = self._query(
            "SELECT name, density_kg_m3, force_ratio, friction, lift_count, last_update "
            "FROM materials ORDER BY name")
        return [MaterialRecord(*row).validated() for row in rows]

    def update(self, observed: MaterialRecord, now: float | None = None) -> MaterialRecord:
        """Fold one lift's observation into the record of its material (§4.8).

        A new material is stored as observed (it needs a density); a known one
        is blended field by field with the weight ``k``. Returns the stored
        record. The change is durable when this returns.
        """
        obs = observed.validated(observation=True)
        stamp = _stamp("now", time.time() if now is None else now)
        k = self.memory_weight
        with _transaction(self._db, self.path):
            old = self.lookup(obs.material)
            if old is None:
                if obs.density_kg_m3 == 0:
                    raise RecordError(
                        f"material '{obs.material}' is new: its first record needs a density > 0")
                new = MaterialRecord(obs.material, obs.density_kg_m3, obs.force_ratio,
                                     obs.friction, 1, stamp)
            else:
                density = (old.density_kg_m3 if obs.density_kg_m3 == 0
                           else blend(old.density_kg_m3, obs.density_kg_m3, k))
                new = MaterialRecord(obs.material, density,
                                     blend(old.force_ratio, obs.force_ratio, k),
                                     blend(old.friction, obs.friction, k),
                                     min(old.lift_count + 1, MAX_LIFT_COUNT), stamp)
            self._write(new)
        return new

    def _write(self, rec: MaterialRecord) -> None:
        self._db.execute(
            "INSERT INTO materials (name, density_kg_m3, force_ratio, friction, lift_count, "
            "last_update) VALUES (?, ?, ?, ?, ?, ?) ON CONFLICT(name) DO UPDATE SET "
            "density_kg_m3=excluded.density_kg_m3, force_ratio=excluded.force_ratio, "
            "friction=excluded.friction, lift_count=excluded.lift_count, "
            "last_update=excluded.last_update",
            (rec.material, rec.density_kg_m3, rec.force_ratio, rec.friction, rec.lift_count,
             rec.last_update))

    # -- short-term memory -------------------------------------------------------
    def last_object(self) -> LastObject | None:
        """The last object stored, or None."""
        rows = self._query(
            "SELECT visual_id, material, force_ratio_thumb, force_ratio_finger, weight_n, stamp "
            "FROM last_object WHERE slot = 1")
        return LastObject(*rows[0]).validated() if rows else None

    def set_last_object(self, obj: LastObject, now: float | None = None) -> LastObject:
        """Replace the short-term memory; returns what was stored."""
        checked = obj.validated()
        stamp = _stamp("now", time.time() if now is None else now)
        stored = LastObject(checked.visual_id, checked.material, checked.force_ratio_thumb,
                            checked.force_ratio_finger, checked.weight_n, stamp)
        with _transaction(self._db, self.path):
            self._write_last(stored)
        return stored

    def _write_last(self, obj: LastObject) -> None:
        self._db.execute(
            "INSERT INTO last_object (slot, visual_id, material, force_ratio_thumb, "
            "force_ratio_finger, weight_n, stamp) VALUES (1, ?, ?, ?, ?, ?, ?) "
            "ON CONFLICT(slot) DO UPDATE SET visual_id=excluded.visual_id, "
            "material=excluded.material, force_ratio_thumb=excluded.force_ratio_thumb, "
            "force_ratio_finger=excluded.force_ratio_finger, weight_n=excluded.weight_n, "
            "stamp=excluded.stamp",
            (obj.visual_id, obj.material, obj.force_ratio_thumb, obj.force_ratio_finger,
             obj.weight_n, obj.stamp))

    # -- exchange ----------------------------------------------------------------
    def export_json(self, path: str | Path) -> int:
        """Write every record (and the last object) to a JSON file; returns the count."""
        doc = {
            "format": "dexgrip-memory",
            "schema_version": SCHEMA_VERSION,
            "materials": [r.to_dict() for r in self.materials()],
            "last_object": (lo.to_dict() if (lo := self.last_object()) else None),
        }
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        try:
            tmp.write_text(json.dumps(doc, indent=2) + "\n")
            tmp.replace(path)
        except OSError as exc:
            raise UserError(f"cannot write {path}: {exc.strerror}") from None
        return len(doc["materials"])

    def import_json(self, path: str | Path) -> int:
        """Replace the records of the materials in a JSON export; all or nothing."""
        path = Path(path)
        try:
            doc = json.loads(path.read_bytes().decode("utf-8"))
        except FileNotFoundError:
            raise UserError(f"no such file: {path}") from None
        except OSError as exc:
            raise UserError(f"cannot read {path}: {exc.strerror}") from None
        except UnicodeDecodeError as exc:
            raise UserError(f"{path} is not UTF-8 text (byte {exc.start})") from None
        except json.JSONDecodeError as exc:
            raise UserError(f"{path} is not valid JSON (line {exc.lineno}: {exc.msg})") from None
        except RecursionError:
            raise UserError(f"{path} is nested too deeply to be a memory export") from None
        if not isinstance(doc, dict) or doc.get("format") != "dexgrip-memory":
            raise UserError(f"{path} is not a dexgrip memory export")
        if doc.get("schema_version") != SCHEMA_VERSION:
            raise UserError(f"{path} has schema version {doc.get('schema_version')!r}, "
                            f"expected {SCHEMA_VERSION}")
        items = doc.get("materials")
        if not isinstance(items, list):
            raise UserError(f"{path}: 'materials' must be a list")
        records = []
        for i, item in enumerate(items):
            if not isinstance(item, dict):
                raise UserError(f"{path}: materials[{i}] must be an object")
            try:
                records.append(MaterialRecord(**item).validated())
            except TypeError:
                raise UserError(f"{path}: materials[{i}] has missing or unknown fields") from None
            except RecordError as exc:
                raise UserError(f"{path}: materials[{i}]: {exc}") from None
        last = None
        if doc.get("last_object") is not None:
            if not isinstance(doc["last_object"], dict):
                raise UserError(f"{path}: last_object must be an object or null")
            try:
                last = LastObject(**doc["last_object"]).validated()
            except (TypeError, RecordError) as exc:
                raise UserError(f"{path}: last_object: {exc}") from None
        with _transaction(self._db, self.path):  # records and last object together, or nothing
            for rec in records:
                self._write(rec)
            if last is not None:
                self._write_last(last)
        return len(records)
