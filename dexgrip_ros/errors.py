"""Errors that carry a message meant for a person.

Anything raised as :class:`UserError` (or a subclass) is reported by the
``dexgrip`` command as a single line on stderr with a non-zero exit, never as
a traceback; nodes log it and keep running.
"""

import math


class UserError(Exception):
    """Bad input from a user: a file, a parameter, a command-line value."""


class SpecError(UserError, ValueError):
    """An object, material or scene specification is invalid."""


def finite_number(value: object, what: str, error: type[UserError] = UserError) -> float:
    """``value`` as a finite float, else ``error`` saying "<what> must be ..."."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise error(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise error(f"{what} must be finite, got {value!r}")
    return number


#: Longest name or label accepted (material names, visual ids, object names).
MAX_LABEL_LEN = 128


def label(value: object, what: str, error: type[UserError] = UserError) -> str:
    """``value`` as a name a person can read, else ``error``.

    A non-empty printable string of at most :data:`MAX_LABEL_LEN` characters
    without surrounding spaces.
    """
    if not isinstance(value, str) or not value.strip():
        raise error(f"{what} must be a non-empty string")
    if value != value.strip() or not value.isprintable():
        raise error(f"{what} must not have surrounding spaces or control characters, "
                    f"got {value!r}")
    if len(value) > MAX_LABEL_LEN:
        raise error(f"{what} must be at most {MAX_LABEL_LEN} characters, got {len(value)}")
    return value
