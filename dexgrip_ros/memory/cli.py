"""``dexgrip memory list|show|export|import``: the memory database for people."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from dexgrip_ros.cliutil import emit
from dexgrip_ros.errors import UserError
from dexgrip_ros.memory.store import MemoryStore
from dexgrip_ros.paths import default_memory_database


def register_commands(sub: argparse._SubParsersAction) -> None:
    """Add the ``memory`` sub-command."""
    parser = sub.add_parser("memory", help="inspect, export and import the material memory")
    parser.add_argument("--database", type=Path, default=None, metavar="PATH",
                        help=f"SQLite file (default: {default_memory_database()})")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", parser_class=type(parser))
    actions.required = True
    p = actions.add_parser("list", help="list every material in long-term memory")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_list)
    p = actions.add_parser("show", help="show one material (and the last object)")
    p.add_argument("material")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_show)
    p = actions.add_parser("export", help="write all records to a JSON file")
    p.add_argument("file", type=Path)
    p.set_defaults(func=_export)
    p = actions.add_parser("import", help="load records from a JSON export (all or nothing)")
    p.add_argument("file", type=Path)
    p.set_defaults(func=_import)


def _open(args: argparse.Namespace, must_exist: bool = True) -> MemoryStore:
    """The store; read-only (never creating or changing a file) unless importing."""
    path = args.database or default_memory_database()
    if must_exist and not Path(path).exists():
        raise UserError(f"no memory database at {path} (run memory_node or import one)")
    return MemoryStore(path, readonly=must_exist)


def _fmt_time(stamp: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(stamp)) if stamp else "-"


def _list(args: argparse.Namespace) -> int:
    with _open(args) as store:
        records = store.materials()
    lines = [f"{'material':<16} {'density':>9} {'ratio':>7} {'friction':>8} {'lifts':>5}  updated"]
    lines += [f"{r.material:<16} {r.density_kg_m3:9.1f} {r.force_ratio:7.3f} {r.friction:8.3f} "
              f"{r.lift_count:5d}  {_fmt_time(r.last_update)}" for r in records]
    emit(args, {"materials": [r.to_dict() for r in records]},
         "\n".join(lines) if records else "memory is empty")
    return 0


def _show(args: argparse.Namespace) -> int:
    with _open(args) as store:
        rec = store.lookup(args.material)
        last = store.last_object()
    if rec is None:
        raise UserError(f"material '{args.material}' is not in memory")
    summary = (f"{rec.material}: density {rec.density_kg_m3:.1f} kg/m^3, force ratio "
               f"{rec.force_ratio:.3f}, friction {rec.friction:.3f}, {rec.lift_count} lifts, "
               f"updated {_fmt_time(rec.last_update)}")
    emit(args, {"record": rec.to_dict(), "last_object": last.to_dict() if last else None},
         summary)
    return 0


def _export(args: argparse.Namespace) -> int:
    with _open(args) as store:
        count = store.export_json(args.file)
    print(f"exported {count} materials to {args.file}")
    return 0


def _import(args: argparse.Namespace) -> int:
    if not args.file.is_file():
        raise UserError(f"no such file: {args.file}")
    with _open(args, must_exist=False) as store:
        count = store.import_json(args.file)
    print(f"imported {count} materials into {store.path}")
    return 0
