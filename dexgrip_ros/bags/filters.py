"""Which topics a recorder takes: names or shell-style patterns, to include and exclude."""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Iterable

from dexgrip_ros.errors import UserError

# a ROS name, or a pattern of one (fnmatch: * ? [..])
_ENTRY = re.compile(r"^/?[A-Za-z0-9_~{}*?\[\]!/-]+$")


def absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def is_hidden(name: str) -> bool:
    """A name with a component starting with '_' (ROS convention for hidden topics)."""
    return any(part.startswith("_") for part in name.split("/") if part)


class TopicFilter:
    """``include`` (empty = every topic) minus ``exclude``; hidden topics only if asked.

    Entries are topic names (a leading '/' is optional) or fnmatch patterns
    such as ``/tactile/*/taxels``. A malformed entry is a UserError.
    """

    def __init__(self, include: Iterable[str] = (), exclude: Iterable[str] = (),
                 include_hidden: bool = False) -> None:
        self.include = [self._entry(e, "topics") for e in include]
        self.exclude = [self._entry(e, "exclude") for e in exclude]
        self.include_hidden = include_hidden

    @staticmethod
    def _entry(entry: str, what: str) -> str:
        if not isinstance(entry, str) or not _ENTRY.match(entry.strip()):
            raise UserError(f"{what}: '{entry}' is not a topic name or pattern")
        return absolute(entry.strip())

    def __call__(self, topic: str) -> bool:
        topic = absolute(topic)
        if is_hidden(topic) and not self.include_hidden:
            return False
        if self.include and not any(fnmatch.fnmatchcase(topic, p) for p in self.include):
            return False
        return not any(fnmatch.fnmatchcase(topic, p) for p in self.exclude)

    def unmatched(self, topics: Iterable[str]) -> list[str]:
        """Include entries that match none of ``topics`` (to report a misspelt filter)."""
        names = [absolute(t) for t in topics]
        return [p for p in self.include if not any(fnmatch.fnmatchcase(n, p) for n in names)]
