"""What every dexgrip node shares: the Jazzy ``main()`` idiom and parameter checks.

Nodes stay thin adapters over the functional core; this module keeps the
boilerplate in one place so each node's ``main()`` is a single call.
"""

from __future__ import annotations

import re
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter

from dexgrip_ros.errors import UserError

# rcl appends C source locations (", at /project/src/...") to its messages.
_RCL_LOCATION = re.compile(r",? at /\S+:\d+")


def rcl_error_line(exc: BaseException) -> str:
    """The first line of an rcl/rclpy error, without C source locations."""
    text = _RCL_LOCATION.sub("", str(exc)).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def check_params_files(argv: Sequence[str]) -> str | None:
    """Check every ``--params-file`` in ``argv``: it exists and is a YAML mapping.

    rcl would report the same problems, but with extra log lines and C source
    locations; checking first gives the user one clear line.
    """
    import yaml

    args = list(argv)
    for i, arg in enumerate(args):
        if arg != "--params-file":
            continue
        if i + 1 >= len(args):
            return "--params-file needs a file name"
        path = args[i + 1]
        try:
            with open(path, encoding="utf-8") as handle:
                doc = yaml.safe_load(handle)
        except FileNotFoundError:
            return f"params file not found: {path}"
        except OSError as exc:
            return f"cannot read params file {path}: {exc.strerror}"
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" (line {mark.line + 1})" if mark is not None else ""
            return f"params file {path} is not valid YAML{where}"
        if not isinstance(doc, dict):
            return f"params file {path} must map node names to 'ros__parameters'"
    return None


#: Longest a spinning node waits in rcl_wait before Python gets to run (s).
SPIN_WAKE_S = 0.1


def spin_interruptibly(node: Node, wake_s: float = SPIN_WAKE_S) -> None:
    """``rclpy.spin(node)``, but back in Python at least every ``wake_s`` seconds.

    Why: a SIGINT is acted on by Python's handler, which only runs when the main
    thread executes Python code; rclpy wakes its wait set for it, but in the test
    suite a few node stops in a hundred (memory_node after a service call) stayed in
    rcl_wait with the signal pending until it was killed 10 s later. Waking
    periodically makes the stop certain; 10 wake-ups a second cost nothing.
    """
    if not (isinstance(wake_s, (int, float)) and 0.0 < wake_s <= 1.0):
        raise ValueError(f"spin_interruptibly: wake_s must be in (0, 1] s, got {wake_s!r}")
    executor = rclpy.get_global_executor()
    executor.add_node(node)
    try:
        while executor.context.ok():
            executor.spin_once(timeout_sec=wake_s)
    finally:
        executor.remove_node(node)


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Initialise rclpy, spin the node made by ``factory``, shut down cleanly.

    A node that cannot start (bad parameters, an unusable file) raises
    :class:`UserError` from its constructor: that becomes one line on stderr
    and exit code 1, never a traceback. Bad ROS arguments (for example a
    malformed ``--params-file``) give exit code 2.
    """
    from rclpy._rclpy_pybind11 import RCLError  # the C extension's error type

    argv = list(sys.argv if args is None else args)
    problem = check_params_files(argv)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    try:
        rclpy.init(args=argv)
    except (RCLError, ValueError) as exc:
        print(f"error: {rcl_error_line(exc)}", file=sys.stderr)
        return 2
    node = None
    code = 0
    try:
        node = factory()
        spin_interruptibly(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (UserError, RCLError, ParameterException, NameValidationException) as exc:
        if isinstance(exc, RCLError) and not rclpy.ok():
            pass  # a callback raced the shutdown (SIGINT/SIGTERM): a clean stop
        else:
            print(f"error: {rcl_error_line(exc)}", file=sys.stderr)
            code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def float_param(description: str, lo: float | None = None, hi: float | None = None,
                read_only: bool = False, unit: str = "") -> ParameterDescriptor:
    """A descriptor for a double parameter, with an inclusive range if given."""
    desc = ParameterDescriptor(description=description + (f" [{unit}]" if unit else ""),
                               read_only=read_only)
    if lo is not None and hi is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi))]
    return desc


def int_param(description: str, lo: int, hi: int, read_only: bool = False) -> ParameterDescriptor:
    """A descriptor for an integer parameter with an inclusive range."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    return desc


def plain_param(description: str, read_only: bool = False) -> ParameterDescriptor:
    """A descriptor without a range (strings, booleans, arrays)."""
    return ParameterDescriptor(description=description, read_only=read_only)


class ParameterValidator:
    """Validate parameter changes with per-name check functions.

    Each check gets the new value and returns an error message or None. The
    same checks run on the values the node starts with (so a bad value in a
    params file stops the node with a clear message) and, through the
    set-parameters callback, on every later change (which is then refused
    and the node keeps its old value).
    """

    def __init__(self, node: Node, checks: dict[str, Callable[[Any], str | None]]) -> None:
        self._checks = checks
        for name, check in checks.items():
            problem = check(node.get_parameter(name).value)
            if problem:
                raise UserError(f"parameter '{name}': {problem}")
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            check = self._checks.get(param.name)
            problem = check(param.value) if check else None
            if problem:
                return SetParametersResult(successful=False,
                                           reason=f"parameter '{param.name}': {problem}")
        return SetParametersResult(successful=True)


class Spinner:
    """Spin an executor from plain code: wait for a condition, call a service.

    For callers that are not themselves spinning nodes: tests, the demo,
    command-line tools.
    """

    def __init__(self, executor) -> None:
        self.executor = executor

    def spin_until(self, cond: Callable[[], bool], timeout: float = 10.0) -> bool:
        """Spin until ``cond()`` holds (True) or ``timeout`` seconds pass (False)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return cond()

    def call(self, client, request, timeout: float = 15.0, resend_s: float | None = 1.0):
        """Call a service and return its response; UserError if there is none.

        A request sent before the server's DDS endpoints have matched the
        client is lost (service requests are volatile), and a server that was
        killed stays visible to ``wait_for_service`` until its lease expires;
        so an unanswered request is sent again every ``resend_s`` seconds.
        Pass ``resend_s=None`` for requests that must not be repeated.
        """
        deadline = time.monotonic() + timeout
        if not client.wait_for_service(timeout_sec=timeout):
            raise UserError(f"service {client.srv_name} is not available")
        while time.monotonic() < deadline:
            future = client.call_async(request)
            wait = deadline - time.monotonic() if resend_s is None else resend_s
            if self.spin_until(future.done, min(wait, deadline - time.monotonic())):
                return future.result()
            client.remove_pending_request(future)
        raise UserError(f"service {client.srv_name} did not answer within {timeout:g} s")
