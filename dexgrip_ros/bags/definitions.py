"""Full message definitions for MCAP schemas, as rosbag2 writes them.

A schema of encoding ``ros2msg`` holds the ``.msg`` text of the type followed
by that of every type it uses, recursively, each after a separator line of 80
``=`` and ``MSG: pkg/Type``. With it a reader that lacks our packages
(Foxglove, ``rosbags``, ``mcap_ros2``) still decodes our messages. The text is
read from ``share/<pkg>/msg/<Type>.msg`` of the ament index, the same files
rosbag2's ``LocalMessageDefinitionSource`` reads, with the same dependency
rules (first token of each line, primitives skipped, a bare type name belongs
to the package of the file that names it, dependencies in sorted order, each
type once).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

from dexgrip_ros.errors import UserError

SEPARATOR = "=" * 80 + "\n"

# "foo_msgs/Bar" or "foo_msgs/msg/Bar"
_TYPE_NAME = re.compile(r"^([A-Za-z0-9_]+)/(?:msg/)?([A-Za-z0-9_]+)$")
# first token of a line of a .msg file: "foo_msgs/Bar" in "foo_msgs/Bar[] bar"
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([A-Za-z0-9_/]+)(?:\[[^\]]*\])?\s+")
PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8",
                        "int16", "uint16", "int32", "uint32", "int64", "uint64", "string",
                        "wstring"})
MAX_DEPTH = 50


class DefinitionNotFound(UserError):
    """No ``.msg`` file for a type in the ament index."""


def split_type(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` → (``pkg``, ``Type``)."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise DefinitionNotFound(f"not a message type name: '{type_name}'")
    return match.group(1), match.group(2)


def share_directory(package: str) -> Path:
    """The package's share directory from the ament index (AMENT_PREFIX_PATH)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError):
        raise DefinitionNotFound(f"package '{package}' is not in the ament index") from None


def msg_text(type_name: str) -> str:
    """The ``.msg`` file of ``type_name`` as written (comments included)."""
    package, name = split_type(type_name)
    path = share_directory(package) / "msg" / f"{name}.msg"
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        raise DefinitionNotFound(f"no definition of {package}/msg/{name} ({path})") from None


def dependencies(text: str, package: str) -> list[str]:
    """Types a ``.msg`` text uses, as ``pkg/Type``, sorted."""
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        token = match.group(1)
        if token in PRIMITIVES:
            continue
        deps.add(token if "/" in token else f"{package}/{token}")
    return sorted(deps)


def full_definition(type_name: str, source: Callable[[str], str] = msg_text) -> str:
    """The concatenated definition of ``type_name`` (``pkg/msg/Type``) and its dependencies."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFound(f"definition of {type_name} nests deeper than {MAX_DEPTH}")
        package, _ = split_type(name)
        text = source(name)
        out = text
        for dep in dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + SEPARATOR + f"MSG: {dep}\n" + append(dep, depth - 1)
        return out

    return append(type_name, MAX_DEPTH)
