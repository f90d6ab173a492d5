"""``dexgrip bench graph|starts``: registered, bad values are one-line errors."""

import pytest

from dexgrip_ros.cli import main


@pytest.mark.parametrize("args, word", [(["bench", "graph", "--rounds", "0"], "--rounds"),
                                        (["bench", "starts", "--ticks", "0"], "--ticks"),
                                        (["bench", "starts", "--starts", "-1"], "--starts")])
def test_bad_values_are_one_line_errors(args, word, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dexgrip: error: ") and word in err[0]


def test_graph_benches_are_listed(capsys):
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    out = capsys.readouterr().out
    assert "graph" in out and "starts" in out
