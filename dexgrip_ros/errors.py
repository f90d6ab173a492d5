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


#: Longest echo of a rejected value in an error message (characters of its repr).
MAX_ECHO_LEN = 80


def echo(value: object, limit: int = MAX_ECHO_LEN) -> str:
    """``repr(value)`` cut to ``limit`` characters for an error message (length noted).

    A rejected value may be a string of 10^6 characters from a message: echoed whole,
    every log line and service response carrying it would be as long (and a node's
    /rosout history keeps 1000 of them).
    """
    text = repr(value)
    if len(text) <= limit:
        return text
    size = f" ({len(value)} characters)" if isinstance(value, str) else ""
    return f"{text[:limit]}...{size}"


def finite_number(value: object, what: str, error: type[UserError] = UserError) -> float:
    """``value`` as a finite float, else ``error`` saying "<what> must be ..."."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise error(f"{what} must be a number, got {echo(value)}") from None
    if not math.isfinite(number):
        raise error(f"{what} must be finite, got {echo(value)}")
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
                    f"got {echo(value)}")
    if len(value) > MAX_LABEL_LEN:
        raise error(f"{what} must be at most {MAX_LABEL_LEN} characters, got {len(value)}")
    return value
