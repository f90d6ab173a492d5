"""`dexgrip figures`: every figure in docs/figures/ is one listed command away from the code."""

from pathlib import Path

import pytest

from dexgrip_ros.cli import build_parser, main
from dexgrip_ros.figures import FIGURES, command_for, default_out_dir


def test_every_committed_figure_has_its_command_and_every_command_its_figure():
    committed = {p.name for p in default_out_dir().glob("*.png")}
    assert committed == set(FIGURES)


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_each_figure_command_is_a_valid_command_line(name, tmp_path):
    args = build_parser().parse_args(command_for(name, tmp_path))
    assert callable(args.func)
    written = getattr(args, "plot", None) or getattr(args, "output", None)
    assert Path(written) == tmp_path / name


def test_figures_regenerates_a_figure_into_another_directory(tmp_path, capsys, check_png):
    import matplotlib.image

    assert main(["figures", "--only", "sim_press_profiles", "--out", str(tmp_path)]) == 0
    height, width = matplotlib.image.imread(default_out_dir() / "sim_press_profiles.png").shape[:2]
    check_png(tmp_path / "sim_press_profiles.png", width, height)   # the committed figure's size
    assert "dexgrip experiment press --mu 0.5 --plot" in capsys.readouterr().out


def test_unknown_figures_are_one_line(capsys):
    assert main(["figures", "--only", "nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert "unknown figure 'nope.png'" in err and len(err.splitlines()) == 1
