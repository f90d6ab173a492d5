"""config/foxglove/dexgrip.json names only topics of this graph and fields of their types.

A Foxglove Studio layout is JSON: ``configById`` (panel id -> its config),
``layout`` (the mosaic tree of panel ids), ``globalVariables``, ``userNodes``,
``playbackConfig``. Every message path a panel shows (``/topic.field.sub[-1].@fn``)
is checked here against the graph's topic names (``dexgrip_ros.topics``) and the
message definitions, so a renamed topic or field fails this test instead of
leaving an empty plot.
"""

from __future__ import annotations

import importlib
import json
import re
from pathlib import Path

import pytest

from dexgrip_ros import topics

LAYOUT = Path(__file__).resolve().parents[2] / "config" / "foxglove" / "dexgrip.json"
NUMERIC = {"float", "double", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
           "uint64", "byte", "char", "boolean"}
SCALAR_FUNCTIONS = {"abs", "negative", "sqrt", "round", "sign", "degrees", "radians"}
_SEQ = re.compile(r"^sequence<(.+?)(?:, ?\d+)?>$")
_ARR = re.compile(r"^(.+)\[(\d+)\]$")
_SEGMENT = re.compile(r"^(?P<name>[A-Za-z_]\w*)(?P<index>\[(-?\d+|:)\])?$")


def _topic(name: str) -> str:
    return "/" + name


def graph_topics() -> dict[str, str]:
    """Every topic the layout may name -> its message type (``pkg/msg/Type``).

    From ``dexgrip_ros.topics``; the estimator's and controller's topics fall back to
    their names on the branch that adds them until it lands (then topics.py decides).
    """
    out = {}
    for d in topics.DIGITS:
        out[_topic(topics.taxels(d))] = "dexgrip_interfaces/msg/TaxelArray"
        out[_topic(topics.spikes(d))] = "dexgrip_interfaces/msg/AfferentSpikes"
        out[_topic(topics.wrench(d))] = "geometry_msgs/msg/WrenchStamped"
        out[_topic(topics.taxel_truth(d))] = "dexgrip_interfaces/msg/TaxelGroundTruth"
        slip = getattr(topics, "slip_estimate", lambda digit: f"estimation/{digit}/slip")
        out[_topic(slip(d))] = "dexgrip_interfaces/msg/SlipEstimate"
        friction = getattr(topics, "friction_estimate",
                           lambda digit: f"estimation/{digit}/friction")
        out[_topic(friction(d))] = "dexgrip_interfaces/msg/FrictionEstimate"
    out[_topic(topics.OBJECT_TRUTH)] = "dexgrip_interfaces/msg/ObjectGroundTruth"
    out[_topic(topics.PERCEPT)] = "dexgrip_interfaces/msg/ObjectPercept"
    out[_topic(topics.GRIP_COMMAND)] = "dexgrip_interfaces/msg/GripCommand"
    out[_topic(getattr(topics, "GRASP_STATE", "controller/state"))] = \
        "dexgrip_interfaces/msg/GraspState"
    return out


def message_class(type_name: str):
    pkg, *_, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def check_path(path: str, known: dict[str, str]) -> str:
    """The rosidl type the message path ``path`` ends on; AssertionError if it is wrong."""
    topic = next((t for t in sorted(known, key=len, reverse=True)
                  if path == t or path.startswith(t + ".")), None)
    assert topic is not None, f"{path}: no topic of the graph"
    kind = known[topic]
    rest = path[len(topic) + 1:]
    for seg in rest.split(".") if rest else []:
        if seg.startswith("@"):
            fn = seg[1:]
            if fn == "length":
                assert _SEQ.match(kind) or _ARR.match(kind), f"{path}: @length of {kind}"
                kind = "uint32"
            else:
                assert fn in SCALAR_FUNCTIONS and kind in NUMERIC, f"{path}: @{fn} of {kind}"
            continue
        m = _SEGMENT.match(seg)
        assert m, f"{path}: cannot parse '{seg}'"
        assert "/" in kind and not (_SEQ.match(kind) or _ARR.match(kind)), \
            f"{path}: '{seg}' of {kind}, which has no fields"
        fields = message_class(kind).get_fields_and_field_types()
        assert m["name"] in fields, f"{path}: {kind} has no field '{m['name']}' ({sorted(fields)})"
        kind = fields[m["name"]]
        if m["index"]:
            seq = _SEQ.match(kind) or _ARR.match(kind)
            assert seq, f"{path}: '{seg}' indexes {kind}, not an array"
            if m["index"] != "[:]":
                kind = seq.group(1)
    return kind


def panel_paths(panel_id: str, config: dict) -> list[tuple[str, bool]]:
    """(message path, must end on a number) of every path a panel shows."""
    kind = panel_id.split("!")[0]
    if kind == "Plot":
        return [(p["value"], True) for p in config["paths"]]
    if kind == "StateTransitions":
        return [(p["value"], False) for p in config["paths"]]
    if kind == "RawMessages":
        return [(config["topicPath"], False)]
    raise AssertionError(f"panel {panel_id}: a panel type this test does not check")


def mosaic_leaves(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"first", "second", "direction"}, node
    assert node["direction"] in ("row", "column"), node
    return mosaic_leaves(node["first"]) + mosaic_leaves(node["second"])


@pytest.fixture(scope="module")
def layout() -> dict:
    return json.loads(LAYOUT.read_text())


def test_the_layout_is_a_foxglove_layout_whose_tree_shows_every_panel(layout):
    assert {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"} <= \
        set(layout)
    leaves = mosaic_leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"])        # each panel shown once


def test_every_topic_and_field_path_exists_in_the_graph_and_its_interfaces(layout):
    known = graph_topics()
    shown = set()
    for panel_id, config in layout["configById"].items():
        for path, numeric in panel_paths(panel_id, config):
            kind = check_path(path, known)
            if numeric:
                assert kind in NUMERIC, f"{panel_id}: {path} ends on {kind}, not a number"
            shown.add(path.split(".")[0])
    # what issue 11 asks the layout to show: forces per digit, height, phase, slip, spikes
    for d in topics.DIGITS:
        assert _topic(topics.wrench(d)) in shown and _topic(topics.spikes(d)) in shown
    assert {_topic(topics.OBJECT_TRUTH), _topic(topics.GRIP_COMMAND)} <= shown
    assert any(known[t].endswith("/GraspState") for t in shown)
    assert any(known[t].endswith("/SlipEstimate") for t in shown)


@pytest.mark.parametrize("path", [
    "/fingertip/thumb/wrench.wrench.force.w",         # no such field
    "/tactile/thumb/taxel.normal_n",                  # no such topic
    "/controller/state.phase.@negative",              # a string negated
    "/grip/command.grip_force_n.@length",             # the length of a number
    "/sim/ground_truth/object.pose[0]",               # a message indexed
])
def test_the_checker_refuses_wrong_paths(path):
    with pytest.raises(AssertionError):
        check_path(path, graph_topics())
