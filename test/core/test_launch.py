"""The launcher's supervision, on stand-in node processes (no ROS needed).

Each stand-in is a tiny module run exactly as the launcher runs a node; it
prints, logs when it is stopped and can be told to exit early.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from dexgrip_ros import launch
from dexgrip_ros.errors import UserError
from dexgrip_ros.launch import STOP_ORDER, Launcher
from dexgrip_ros.nodes import GRAPH, RECORDER, NodeEntry

STAND_IN = textwrap.dedent("""
    import os, signal, sys, time
    name, trace = sys.argv[1], os.environ["TRACE"]
    def note(what):
        with open(trace, "a") as f:
            f.write(f"{time.monotonic():.6f} {name} {what}\\n")
    def on_int(*_):
        note("stopped")
        sys.exit(0)
    signal.signal(signal.SIGINT, on_int)
    note(f"started {os.getpid()}")
    print(f"hello from {name}", flush=True)
    print(f"warning line of {name}", file=sys.stderr, flush=True)
    if os.environ.get("EXIT_" + name):
        sys.exit(int(os.environ["EXIT_" + name]))
    while True:
        time.sleep(0.05)
""")


@pytest.fixture
def stand_ins(tmp_path, monkeypatch):
    """Stand-in modules named like the graph's nodes; returns the trace file."""
    (tmp_path / "standin.py").write_text(STAND_IN)
    trace = tmp_path / "trace.txt"
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    monkeypatch.setenv("TRACE", str(trace))
    return trace


def entries(*names: str) -> list[NodeEntry]:
    return [NodeEntry(n, "standin", "") for n in names]


def make(nodes, lines, **kw) -> Launcher:
    la = Launcher(nodes, out=lines.append, **kw)
    for child in la.children:      # the stand-in takes its name as first argument
        child.argv = [child.name, *child.argv]
    return la


def trace_events(trace: Path) -> list[tuple[float, str, str]]:
    out = []
    for line in trace.read_text().splitlines():
        t, name, what = line.split(" ", 2)
        out.append((float(t), name, what))
    return out


def wait_for(cond, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.05)
    return cond()


def test_streams_every_line_with_the_node_name_and_stops_in_order(stand_ins, tmp_path):
    lines: list[str] = []
    names = ["recorder_node", "memory_node", "sim_node", "estimator_node", "afferent_node",
             "controller_node"]
    assert sorted(names) == sorted(STOP_ORDER)
    la = make(entries(*names), lines, log_dir=tmp_path / "logs")
    la.start()
    assert wait_for(lambda: all(f"[{n}] hello from {n}" in lines for n in names))
    assert "[sim_node] warning line of sim_node" in lines      # stderr too
    codes = la.shutdown()
    assert codes == {n: 0 for n in STOP_ORDER}
    stopped = [name for _, name, what in trace_events(stand_ins) if what == "stopped"]
    assert stopped == list(STOP_ORDER)        # controller, then sim first; recorder last
    assert stopped[-1] == "recorder_node"
    assert "hello from memory_node" in (tmp_path / "logs" / "memory_node.log").read_text()


def test_an_exit_is_reported_and_respawned_up_to_the_limit(stand_ins, monkeypatch):
    monkeypatch.setenv("EXIT_sim_node", "3")
    monkeypatch.setattr(launch, "RESPAWN_DELAY_S", 0.0)
    lines: list[str] = []
    la = make(entries("sim_node", "afferent_node"), lines, respawn=True, respawn_max=2)
    la.start()
    try:
        assert wait_for(lambda: (la.supervise_once(), any("not restarted again" in x
                                                          for x in lines))[1])
    finally:
        la.shutdown()
    assert sum("[launch] sim_node exited with code 3" in x for x in lines) == 3
    assert sum("[launch] restarted sim_node" in x for x in lines) == 2
    assert not any("afferent_node exited" in x for x in lines)   # the others keep running
    starts = [w for _, n, w in trace_events(stand_ins) if n == "sim_node" and "started" in w]
    assert len(starts) == 3


def test_without_respawn_an_exit_is_only_reported(stand_ins, monkeypatch):
    monkeypatch.setenv("EXIT_afferent_node", "1")
    lines: list[str] = []
    la = make(entries("sim_node", "afferent_node"), lines)
    la.start()
    try:
        assert wait_for(lambda: (la.supervise_once(),
                                 "[launch] afferent_node exited with code 1" in lines)[1])
        time.sleep(0.3)
        la.supervise_once()
        assert la.alive() == ["sim_node"]
    finally:
        la.shutdown()
    assert lines.count("[launch] afferent_node exited with code 1") == 1


def launcher_process(tmp_path: Path, names: tuple[str, ...], **popen) -> subprocess.Popen:
    """A launcher of stand-ins ``names`` in a process of its own (to signal or kill it)."""
    script = tmp_path / "run_launcher.py"
    script.write_text(textwrap.dedent(f"""
        import sys
        from dexgrip_ros.launch import Launcher, NodeEntry
        la = Launcher([NodeEntry(n, "standin", "") for n in {names!r}])
        for c in la.children:
            c.argv = [c.name, *c.argv]
        sys.exit(la.run())
    """))
    return subprocess.Popen([sys.executable, str(script)], env=os.environ, **popen)


def test_a_killed_launcher_leaves_no_orphans(stand_ins, tmp_path):
    """SIGKILL of the launcher: the kernel stops its children (PR_SET_PDEATHSIG)."""
    proc = launcher_process(tmp_path, ("sim_node", "afferent_node"), stdout=subprocess.DEVNULL)
    try:
        assert wait_for(lambda: stand_ins.exists() and sum(
            "started" in w for _, _, w in trace_events(stand_ins)) == 2)
        pids = [int(w.split()[1]) for _, _, w in trace_events(stand_ins) if "started" in w]
        proc.send_signal(signal.SIGKILL)
        proc.wait(5)
        assert wait_for(lambda: not any(_alive(p) for p in pids), 5.0), pids
    finally:
        if proc.poll() is None:
            proc.kill()


def test_sigterm_stops_the_graph_in_order_and_exits_zero(stand_ins, tmp_path):
    proc = launcher_process(tmp_path, ("memory_node", "sim_node"), stdout=subprocess.PIPE,
                            text=True)
    assert wait_for(lambda: stand_ins.exists() and sum(
        "started" in w for _, _, w in trace_events(stand_ins)) == 2)
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    stopped = [n for _, n, w in trace_events(stand_ins) if w == "stopped"]
    assert stopped == ["sim_node", "memory_node"]
    pids = [int(w.split()[1]) for _, _, w in trace_events(stand_ins) if "started" in w]
    assert not any(_alive(p) for p in pids)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:   # a zombie is dead: it only waits to be reaped
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


# ------------------------------------------------------------ inputs and errors
def test_the_default_params_file_is_valid_and_covers_the_graph():
    params = launch.read_params_file(launch.default_params_path())
    assert {e.name for e in GRAPH} <= set(params)
    assert params["sim_node"]["step_hz"] == 1000.0


@pytest.mark.parametrize("text, message", [
    ("", "must map node names"),
    ("sim_node: [1, 2]", "'sim_node' needs a 'ros__parameters' mapping"),
    ("sim_node:\n  params: {}", "'sim_node' needs a 'ros__parameters' mapping"),
    ("sim_node: {ros__parameters: {a: 1}\n", "is not valid YAML (line"),
])
def test_bad_params_files_are_one_line(tmp_path, text, message):
    path = tmp_path / "p.yaml"
    path.write_text(text)
    with pytest.raises(UserError, match=message.replace("(", r"\(")):
        launch.read_params_file(path)


def test_node_selection():
    assert [e.name for e in launch.select_nodes(None, record=False)] == [e.name for e in GRAPH]
    chosen = launch.select_nodes(["afferent_node", "sim_node"], record=True)
    assert [e.name for e in chosen] == ["recorder_node", "sim_node", "afferent_node"]
    assert chosen[0] is RECORDER
    with pytest.raises(UserError, match="unknown node.*controller_nod"):
        launch.select_nodes(["controller_nod"], record=False)


def test_every_graph_node_is_an_installed_executable():
    import runpy
    root = Path(__file__).resolve().parents[2]
    cwd = os.getcwd()
    os.chdir(root)
    try:
        nodes = runpy.run_path(str(root / "setup.py"), run_name="dexgrip_setup_inspect")["NODES"]
    finally:
        os.chdir(cwd)
    for entry in GRAPH:
        assert nodes[entry.name] == entry.module
        assert entry.load().NAME == entry.name          # the class is the node it names
    assert set(nodes) - {e.name for e in GRAPH} == {RECORDER.name}
    assert nodes[RECORDER.name] == RECORDER.module and RECORDER.load().NAME == RECORDER.name


@pytest.mark.parametrize("argv, message", [
    (["launch", "--nodes", "nope"], "unknown node(s) nope"),
    (["launch", "--domain-id", "300"], "expected a number in [0, 232], got '300'"),
    (["launch", "--domain-id", "x"], "expected a number in [0, 232], got 'x'"),
    (["launch", "--params", "/nonexistent/p.yaml"], "params file not found"),
    (["launch", "--respawn-max", "-1"], "--respawn-max must be >= 0"),
    (["launch", "--record", "/nonexistent-dir/bag"], "cannot create it in /nonexistent-dir"),
])
def test_cli_bad_input_is_one_line_exit_2(argv, message, capsys):
    from dexgrip_ros.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:     # argparse's own errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_the_ros2_launch_file_is_installed_and_names_the_same_graph():
    """`ros2 launch dexgrip_ros dexgrip.launch.py` finds the file in the package share."""
    import ast

    from ament_index_python.packages import get_package_share_directory

    installed = Path(get_package_share_directory("dexgrip_ros")) / "launch" / "dexgrip.launch.py"
    assert installed.is_file()
    tree = ast.parse(installed.read_text())
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                and n.module == "dexgrip_ros.nodes" for a in n.names}
    assert {"GRAPH", "RECORDER"} <= imported      # one node list for both launchers
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description"
               for n in tree.body)
    share_params = installed.parents[1] / "config" / "graph.yaml"
    assert launch.read_params_file(share_params) == launch.read_params_file(
        launch.default_params_path())


def test_a_binary_params_file_is_one_line_for_nodes_and_launcher(tmp_path):
    from dexgrip_ros.nodeutil import check_params_files

    path = tmp_path / "bin.yaml"
    path.write_bytes(b"\xff\xfe\x00binary")
    assert check_params_files(["--params-file", str(path)]) == \
        f"params file {path} is not UTF-8 text"
    with pytest.raises(UserError, match="is not UTF-8 text"):
        launch.read_params_file(path)


@pytest.mark.parametrize("name", ["2026", "lift #1", "a: b", "[x]", "yes"])
def test_the_record_dir_reaches_the_recorder_as_one_string(name):
    """rcl reads a -p value as YAML: an unquoted 2026 was an INTEGER (the recorder refused
    to start and the graph ran with no bag), 'lift #1' lost its comment part."""
    import yaml

    from dexgrip_ros.nodes import RECORDER

    la = Launcher([RECORDER], out=lambda _line: None, record_dir=Path(name))  # relative
    argv = la.children[0].argv
    value = argv[argv.index("-p") + 1]
    assert value.startswith("output:=")
    assert yaml.safe_load(value[len("output:="):]) == name


def test_a_log_dir_whose_node_log_is_a_directory_is_one_line_exit_2(tmp_path, capsys):
    from dexgrip_ros.cli import main

    (tmp_path / "memory_node.log").mkdir()
    code = main(["launch", "--nodes", "memory_node", "--log-dir", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "memory_node.log is not a file" in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize("value, kinds", [('[1, "a"]', "integer and string"),
                                          ("[1, 2.0]", "integer and double"),
                                          ("[true, 1]", "bool and integer")])
def test_a_params_file_list_of_mixed_types_is_one_line(value, kinds, tmp_path):
    """rcl refuses such a list in every node, each with its own multi-line error."""
    p = tmp_path / "p.yaml"
    p.write_text(f"memory_node:\n  ros__parameters:\n    sub:\n      foo: {value}\n"
                 "    ok: [1, 2]\n")
    with pytest.raises(UserError, match=f"'memory_node': sub.foo mixes {kinds}"):
        launch.read_params_file(p)
