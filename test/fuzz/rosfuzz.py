"""Hostile rosidl messages for fuzzing nodes: any message type, from its own field table.

The generator reads ``get_fields_and_field_types()`` of a message class, so it
follows every interface change without edits and fuzzes new nodes' topics and
services as they appear. Two kinds of message:

- *mutants*: a valid template (a message the node really receives) with one to
  three fields, possibly nested, replaced by hostile values: the inputs that
  pass a first length check and reach deeper code;
- *randoms*: every field hostile.

Hostile values per type: NaN, ±inf, signed zero, the type's extremes, huge and
negative numbers, empty and oversized sequences (up to ``max_len``), unicode,
control characters, SQL-looking and oversized strings, invalid nanoseconds in
nested times. Only values the message class accepts are produced (what DDS
can carry); a setter's refusal is skipped.
"""

from __future__ import annotations

import array
import copy
import importlib
import math
import random
import re
from typing import Any

F32_MAX = 3.4028234663852886e38
#: Longest hostile string (characters).
MAX_STRING = 1_000_000
_INT_RANGES = {
    "int8": (-2**7, 2**7 - 1), "uint8": (0, 2**8 - 1), "byte": (0, 255), "char": (0, 255),
    "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
}
_STRINGS = ["", " ", "thumb", "finger", "unknown", "x" * 300, "\u00e9\u00df\u4e2d\u6587\U0001f600",
            "\u202e\u202d", "a\tb\nc\r", "\x01\x1f\x7f", "'; DROP TABLE materials; --",
            "../../etc/passwd", "/tmp/../../root", "%s%n%x", "${HOME}", "wood ", " wood"]
_SEQ = re.compile(r"^sequence<(.+?)(?:, ?(\d+))?>$")
_ARR = re.compile(r"^(.+)\[(\d+)\]$")
_BOUNDED_STR = re.compile(r"^w?string<=(\d+)$")


def rss_mb() -> float:
    """Resident set size of this process (MB), from /proc, after returning free heap.

    Hostile streams of mixed huge and tiny messages fragment the heap: memory that
    is free but not yet handed back to the kernel would read as growth, so the
    collector runs and glibc's ``malloc_trim`` returns what is free first; what
    remains is what the process really holds.
    """
    import ctypes
    import gc

    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def message_class(type_name: str):
    """``pkg/Type`` (or ``pkg/msg/Type``) → the message class."""
    parts = type_name.split("/")
    pkg, name = parts[0], parts[-1]
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class Fuzzer:
    """Seeded source of hostile messages of any rosidl type."""

    def __init__(self, seed: int = 0, max_len: int = 100_000) -> None:
        self.rng = random.Random(seed)
        self.max_len = max_len

    # -- scalars -------------------------------------------------------------
    def floating(self, single: bool) -> float:
        r = self.rng
        pool = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-45, -1e-45, 1e-300, 1.0, -1.0,
                1e30, -1e30, F32_MAX, -F32_MAX]
        if not single:
            pool += [1e308, -1e308, 5e-324]
        if r.random() < 0.5:
            return r.choice(pool)
        return r.gauss(0.0, 1.0) * 10.0 ** r.randint(-12, 38 if single else 300)

    def integer(self, kind: str) -> int:
        lo, hi = _INT_RANGES[kind]
        r = self.rng
        pool = [lo, hi, 0, 1, hi // 2 + 1] + ([-1] if lo < 0 else [])
        return r.choice(pool) if r.random() < 0.6 else r.randint(lo, hi)

    def string(self, bound: int | None = None) -> str:
        r = self.rng
        s = r.choice(_STRINGS) if r.random() < 0.8 else "".join(
            chr(r.randint(1, 0x10FFFF)) for _ in range(r.randint(1, 50)))
        s = "".join(c for c in s if not 0xD800 <= ord(c) <= 0xDFFF)   # no lone surrogates
        if r.random() < 0.02:
            s = "w" * r.randint(10_000, MAX_STRING)
        return s[:bound] if bound is not None else s

    def length(self, bound: int | None) -> int:
        r = self.rng
        choice = r.random()
        if choice < 0.2:
            n = 0
        elif choice < 0.4:
            n = 1
        elif choice < 0.9:
            n = r.randint(2, 2000)
        else:
            n = r.randint(2000, self.max_len)
        return min(n, bound) if bound is not None else n

    # -- any type ------------------------------------------------------------
    def value(self, type_name: str, template: Any = None) -> Any:
        """A hostile value of rosidl type ``type_name`` (``template``: a valid value)."""
        m = _SEQ.match(type_name)
        if m or _ARR.match(type_name):
            if m:
                elem, bound = m.group(1), int(m.group(2)) if m.group(2) else None
                n = self.length(bound)
            else:
                am = _ARR.match(type_name)
                elem, n = am.group(1), int(am.group(2))
            return self.sequence(elem, n, template)
        if type_name in ("float", "double"):
            return self.floating(type_name == "float")
        if type_name in _INT_RANGES:
            return self.integer(type_name)
        if type_name == "boolean":
            return self.rng.random() < 0.5
        if type_name in ("string", "wstring"):
            return self.string()
        bm = _BOUNDED_STR.match(type_name)
        if bm:
            return self.string(int(bm.group(1)))
        if "/" in type_name:
            cls = message_class(type_name)
            return self.random(cls) if template is None else self.mutant(template, 2)
        raise ValueError(f"rosfuzz: unknown rosidl type {type_name!r}")

    def sequence(self, elem: str, n: int, template: Any = None) -> Any:
        r = self.rng
        if elem in ("float", "double"):
            code = "f" if elem == "float" else "d"
            if template is not None and len(template) and r.random() < 0.5:
                # the valid data with a few hostile elements, or resized
                vals = array.array(code, template)
                if r.random() < 0.5 and len(vals):
                    for _ in range(r.randint(1, 5)):
                        vals[r.randrange(len(vals))] = self.floating(elem == "float")
                else:
                    vals = array.array(code, (vals * (n // max(len(vals), 1) + 1))[:n])
                return vals
            fill = self.floating(elem == "float")
            out = array.array(code, [fill]) * n
            for _ in range(min(n, 20)):
                out[r.randrange(n)] = self.floating(elem == "float")
            return out
        if elem in _INT_RANGES:
            lo, hi = _INT_RANGES[elem]
            code = {"int8": "b", "uint8": "B", "byte": "B", "char": "B", "int16": "h",
                    "uint16": "H", "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q"}[elem]
            out = array.array(code, [self.integer(elem)]) * n
            for _ in range(min(n, 20)):
                out[r.randrange(n)] = r.randint(lo, hi)
            return out if elem not in ("byte", "char") else bytes(out)
        if elem == "boolean":
            return [r.random() < 0.5 for _ in range(min(n, 10_000))]
        return [self.value(elem) for _ in range(min(n, 50))]

    def random(self, cls) -> Any:
        """A message of ``cls`` with every field hostile."""
        msg = cls()
        for name, type_name in cls.get_fields_and_field_types().items():
            self._set(msg, name, lambda t=type_name: self.value(t))
        return msg

    def mutant(self, template: Any, max_fields: int = 3) -> Any:
        """A copy of ``template`` with 1..max_fields fields (maybe nested) made hostile."""
        msg = copy.deepcopy(template)
        fields = list(type(msg).get_fields_and_field_types().items())
        for name, type_name in self.rng.sample(fields, k=min(len(fields),
                                                             self.rng.randint(1, max_fields))):
            current = getattr(msg, name)
            self._set(msg, name, lambda t=type_name, c=current: self.value(t, c))
        return msg

    def largest(self, template: Any) -> Any:
        """``template`` with every sequence at ``max_len`` elements, every string longest.

        A stream of these first fills every DDS history slot's payload buffer to
        its high-water mark (buffers grow to the largest sample they held), so
        memory measured afterwards shows what the node keeps, not the pools.
        Nested messages (a service request's spec) are filled too.
        """
        msg = copy.deepcopy(template)
        for name, type_name in type(msg).get_fields_and_field_types().items():
            m = _SEQ.match(type_name)
            if m and m.group(2) is None and "/" not in m.group(1):
                self._set(msg, name, lambda e=m.group(1): self.sequence(e, self.max_len))
            elif type_name in ("string", "wstring"):
                self._set(msg, name, lambda: "w" * MAX_STRING)
            elif "/" in type_name and not m:
                setattr(msg, name, self.largest(getattr(msg, name)))
        return msg

    def stream(self, template: Any, n: int, random_share: float = 0.3):
        """``n`` hostile messages: mostly mutants of ``template``, some randoms."""
        cls = type(template)
        for _ in range(n):
            yield self.random(cls) if self.rng.random() < random_share else self.mutant(template)

    @staticmethod
    def _set(msg: Any, name: str, make) -> None:
        for _ in range(5):                 # a value the class refuses is not on the wire
            try:
                setattr(msg, name, make())
                return
            except (AssertionError, TypeError, ValueError, OverflowError):
                continue
