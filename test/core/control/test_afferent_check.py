"""The afferent check (control/afferent_check.py): the spike stream's lag and silent classes,
read from the grasp's contact on synthetic ticks (the approach's noise, then a contact)."""

from __future__ import annotations

import numpy as np

from dexgrip_ros.control.afferent_check import AfferentCheck
from dexgrip_ros.core.sensing import FA_I, FA_II, SA_I, SA_II

UNITS = np.array([FA_I, SA_I, FA_II, SA_II], np.uint8)
TOUCH = 6           # the taxels read contact from this tick on


def _ticks(n: int = 20) -> list[tuple[float, np.ndarray]]:
    """Per tick: contact force, spike classes. Before contact the sensor's noise makes
    FA-II fire 5 a tick; from contact on FA-I and SA-I fire 30 each, SA-II 2."""
    out = []
    for t in range(n):
        if t < TOUCH:
            out.append((0.0, np.full(5, FA_II, np.uint8)))
        else:
            out.append((0.3 + 0.5 * (t - TOUCH), np.repeat(
                np.array([FA_I, SA_I, FA_II, SA_II], np.uint8), [30, 30, 5, 2])))
    return out


def _check(ticks, lag: int = 0, drop: tuple[int, ...] = ()) -> AfferentCheck:
    """Feed both digits; the spikes ``lag`` ticks late (none before), ``drop`` classes removed."""
    chk = AfferentCheck()
    for t, (fn, _) in enumerate(ticks):
        spikes = ticks[t - lag][1] if t >= lag else np.zeros(0, np.uint8)
        spikes = spikes[~np.isin(spikes, drop)]
        for j in range(2):
            chk.update(j, fn, UNITS, spikes)
    return chk


def test_an_aligned_complete_stream_is_healthy():
    h = _check(_ticks()).health()
    assert h.lag_ticks == 0 and not h.lag_open and h.silent == ()
    assert h.faults(max_lag_ticks=0) == []


def test_a_late_stream_is_measured_by_its_lag_behind_the_contact():
    for lag in (1, 2, 5):
        h = _check(_ticks(), lag=lag).health()
        assert h.lag_ticks == lag and not h.lag_open
        assert h.faults(0) and h.faults(lag) == []


def test_a_stream_without_the_contact_onset_yet_is_at_least_as_late_as_the_contact():
    h = _check(_ticks(14), lag=40).health()
    assert h.lag_open and h.lag_ticks == 14 - TOUCH
    assert "spikes >= 8 ticks behind" in h.faults(0)[0]


def test_a_silent_type_i_class_is_named_and_the_other_classes_do_not_count():
    h = _check(_ticks(), drop=(FA_I,)).health()
    assert h.silent == ("FA_I",) and h.lag_ticks == 0        # SA-I still marks the onset
    assert h.faults(0) == ["FA_I silent at contact"]
    # FA-II and SA-II are not checked (FA-II fires on the sensor's noise alone)
    assert _check(_ticks(), drop=(SA_II,)).health().faults(0) == []


def test_before_both_digits_touch_there_is_no_verdict():
    chk = AfferentCheck()
    for fn, spikes in _ticks()[:TOUCH]:
        chk.update(0, fn, UNITS, spikes)
        chk.update(1, fn, UNITS, spikes)
    h = chk.health()
    assert h.lag_ticks is None and h.faults(0) == []


def test_the_controller_node_imports_no_afferent_model():
    """The controller reads spikes; it names their classes from core.sensing, so bringing it
    up does not pay the afferent model's scipy and numba (seconds on a busy machine)."""
    import os
    import subprocess
    import sys

    code = ("import sys\n"
            "import dexgrip_ros.controller_node, dexgrip_ros.control.phase\n"
            "import dexgrip_ros.control.baselines, dexgrip_ros.control.plot\n"
            "print(sorted({'scipy', 'numba', 'dexgrip_ros.afferents.model',\n"
            "              'dexgrip_ros.afferents.params'} & set(sys.modules)))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, env=os.environ)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout


def test_the_class_codes_are_the_afferent_models():
    from dexgrip_ros.afferents import params
    from dexgrip_ros.core import sensing

    assert (params.FA_I, params.SA_I, params.FA_II, params.SA_II) == (0, 1, 2, 3)
    assert params.CLASS_NAMES is sensing.CLASS_NAMES
    assert {v: k for k, v in params.CLASS_CODES.items()} == sensing.CLASS_NAMES
