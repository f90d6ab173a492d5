"""CLI edge values found by fuzzing (issue 12): one line on stderr and exit 2, never a traceback."""

import pytest

from dexgrip_ros.cli import main


def run(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:          # argparse's own usage errors
        code = exc.code
    return code, capsys.readouterr().err.strip()


@pytest.mark.parametrize("argv, message", [
    (["experiment", "press", "--seed", "-1"], "expected an integer in 0..2147483647, got '-1'"),
    (["experiment", "scripted-lift", "--seed", "2147483648"], "in 0..2147483647"),
    (["experiment", "afferent-signatures", "--seed", "99999999999999999999"], "0..2147483647"),
    (["bench", "afferents", "--duration", "inf"], "expected a number in (0, 3600]"),
    (["bench", "afferents", "--duration", "1e308"], "expected a number in (0, 3600]"),
    (["bench", "afferents", "--duration", "nan"], "expected a number in (0, 3600]"),
    (["bench", "afferents", "--block", "99999999999999999999"], "expected a number in [1, 10000]"),
    (["bench", "afferents", "--repeats", "99999999999999999999"], "expected a number in [1, 1000]"),
    (["experiment", "press", "--plot", "/proc/dexgrip-test.png"], "--plot /proc/dexgrip-test.png"),
    (["experiment", "press", "--plot", "/dev/null/x.png"], "cannot create /dev/null"),
])
def test_bad_values_are_one_line_exit_2(argv, message, capsys):
    code, err = run(argv, capsys)
    assert code == 2, err
    assert message in err, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err


def test_save_figure_reports_an_unwritable_path(tmp_path):
    import matplotlib.pyplot as plt

    from dexgrip_ros.cliutil import save_figure
    from dexgrip_ros.errors import UserError

    fig = plt.figure()
    (tmp_path / "dir.png").mkdir()
    with pytest.raises(UserError, match="cannot write figure"):
        save_figure(fig, tmp_path / "dir.png")
    assert not plt.get_fignums()                 # closed all the same
