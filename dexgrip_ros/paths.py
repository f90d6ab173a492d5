"""Where dexgrip keeps its files: user data (XDG) and installed config."""

from __future__ import annotations

import os
import sys
from pathlib import Path


def user_data_dir() -> Path:
    """``$XDG_DATA_HOME/dexgrip``, defaulting to ``~/.local/share/dexgrip``."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "dexgrip"


def default_memory_database() -> Path:
    """Default SQLite file of the memory node."""
    return user_data_dir() / "memory.sqlite3"


def config_dir() -> Path:
    """The package's ``config/`` directory: the source tree, else the installed share."""
    source = Path(__file__).resolve().parents[1] / "config"
    if source.is_dir():
        return source
    return Path(sys.prefix) / "share" / "dexgrip_ros" / "config"


def read_yaml(path: str | Path, what: str):
    """The YAML document of a data file, parsed as data (``yaml.safe_load``).

    Any problem is one UserError line naming ``what`` and the path: unreadable, not
    UTF-8, not YAML, nested too deeply.
    """
    import yaml

    from dexgrip_ros.errors import UserError

    p = Path(path)
    try:
        return yaml.safe_load(p.read_text())
    except OSError as exc:
        raise UserError(f"{what} {p}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise UserError(f"{what} {p}: not UTF-8 text") from None
    except yaml.YAMLError as exc:
        raise UserError(f"{what} {p}: not YAML ({str(exc).splitlines()[0]})") from None
    except RecursionError:
        raise UserError(f"{what} {p}: nested too deeply") from None
