"""The sub-commands this part registers, through a plain argparse harness."""

import argparse
import json

import numpy as np
import pytest

from dexgrip_ros.errors import UserError
from dexgrip_ros.sim.cli import register_benches, register_experiments


def run(argv, capsys):
    parser = argparse.ArgumentParser(prog="dexgrip")
    sub = parser.add_subparsers(dest="command", required=True)
    register_experiments(sub.add_parser("experiment").add_subparsers(dest="name", required=True))
    register_benches(sub.add_parser("bench").add_subparsers(dest="name", required=True))
    args = parser.parse_args(argv)
    rc = args.func(args)
    return rc, capsys.readouterr().out


def test_press_json(capsys):
    rc, out = run(["experiment", "press", "--mu", "0.5", "--increments", "20", "--json"], capsys)
    d = json.loads(out)
    assert rc == 0 and d["mu"] == 0.5 and len(d["normal_n"]) == 20
    assert len(d["profile_shear_x_n"][0]) == d["cols"]


def test_slip_ramp_json_fields(capsys, tmp_path, check_png):
    png = tmp_path / "ramp.png"
    rc, out = run(["experiment", "slip-ramp", "--mu", "0.5", "--normal", "2", "--steps", "60",
                   "--json", "--plot", str(png)], capsys)
    d = json.loads(out)
    assert {"q_over_mu_p", "slip_fraction"} <= set(d["steps"][0])
    check_png(png, 660, 495)   # 6 x 4.5 in at 110 dpi


def test_scripted_lift_json_and_figure(capsys, tmp_path, check_png):
    png = tmp_path / "lift.png"
    rc, out = run(["experiment", "scripted-lift", "--json", "--plot", str(png)], capsys)
    d = json.loads(out)
    names = [e["name"] for e in d["events"]]
    assert rc == 0 and names[:3] == ["contact", "loading", "liftoff"] and "release" in names
    assert d["max_object_lift_m"] > 0.015
    check_png(png, 990, 770)   # 9 x 7 in at 110 dpi


def test_same_ratio_summary(capsys):
    rc, out = run(["experiment", "same-ratio", "--mu", "0.5,0.9"], capsys)
    assert rc == 0 and "mu=0.5 slides" in out and "mu=0.9 lifts" in out


def test_bench_sim_json(capsys):
    rc, out = run(["bench", "sim", "--repeats", "1", "--duration", "0.1", "--json"], capsys)
    d = json.loads(out)
    assert d["real_time_factor"] > 0 and d["real_time_factor_29x29"] > 0
    assert {g["grid"] for g in d["grids"]} == {"19x19", "29x29"}
    for g in d["grids"]:        # the per-stage split adds up to the step (one run)
        s = d["stage_us"][g["grid"]]
        assert min(s["physics"], s["skin"], s["recording"]) > 0
        assert s["physics"] + s["skin"] + s["recording"] == pytest.approx(s["total"], rel=1e-6)
        assert s["skin"] == g["step_us"]["taxel_model"]


@pytest.mark.parametrize("argv, match", [
    (["experiment", "press", "--mu", "3.5"], r"mu must be in \(0, 3\]"),
    (["experiment", "press", "--rows", "40", "--cols", "40"], "beyond the pad"),
    (["experiment", "same-ratio", "--mu", "0.5,x"], "comma-separated"),
    (["experiment", "slip-ramp", "--normal", "-1"], "normal"),
])
def test_bad_arguments_are_user_errors(capsys, argv, match):
    with pytest.raises(UserError, match=match):
        run(argv, capsys)


def test_slip_ramp_figure_shows_the_curves(capsys, tmp_path):
    """The figure is a real plot (not only a file of some size): a decodable PNG whose
    pixels carry the plotted lines' colours, not just the white page and black axes."""
    import matplotlib.image as mpimg

    png = tmp_path / "ramp.png"
    run(["experiment", "slip-ramp", "--mu", "0.5", "--normal", "2", "--steps", "60",
         "--plot", str(png)], capsys)
    img = mpimg.imread(png)[..., :3]
    assert img.shape[0] > 200 and img.shape[1] > 300
    rgb = img.reshape(-1, 3)
    coloured = np.ptp(rgb, axis=1) > 0.3           # neither white, black nor grey
    assert coloured.mean() > 1e-3
    assert len(np.unique(np.round(rgb[coloured] * 4), axis=0)) >= 2   # at least two colours
