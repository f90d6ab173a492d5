"""The scripted lift and the same-ratio experiment, end to end in the world."""

import numpy as np
import pytest

from dexgrip_ros.control.scripted import T_SLIP
from dexgrip_ros.sim.experiments import run_same_ratio
from dexgrip_ros.sim.lift import scripted_lift


@pytest.fixture(scope="module")
def rec():
    return scripted_lift(slip_perturbation=True, seed=0)


def test_events_come_in_order_from_the_state(rec):
    names = [e[0] for e in rec.events]
    assert names == ["contact", "loading", "liftoff", "hold", "slip", "table_contact", "release"]
    t = {n: (a, b) for n, a, b in rec.events}
    i_lift = int(np.searchsorted(rec.t, t["liftoff"][0]))
    assert rec.table_contact[i_lift - 2] and not rec.table_contact[i_lift + 5]
    assert rec.object_z[i_lift + 50] > rec.object_z[0] + 2e-4
    assert t["hold"][0] <= t["slip"][0] < t["slip"][1] <= t["hold"][1]
    assert t["slip"][0] >= T_SLIP
    assert rec.table_contact[int(np.searchsorted(rec.t, t["table_contact"][0]))]
    assert t["release"][1] > t["release"][0]


def test_lift_raises_object_and_slip_drops_it(rec):
    t = {n: (a, b) for n, a, b in rec.events}
    z0 = rec.object_z[0]
    i_hold = int(np.searchsorted(rec.t, t["hold"][0] + 0.05))
    assert rec.object_z[i_hold] - z0 > 0.02
    i0, i1 = (int(np.searchsorted(rec.t, x)) for x in (t["slip"][0] - 0.01, t["slip"][1] + 0.05))
    assert rec.object_z[i0] - rec.object_z[i1] > 1e-3      # a real slip of the object
    shape = (rec.t.size, rec.skin.rows, rec.skin.cols)
    for d in ("thumb", "finger"):
        assert rec.normal_n[d].shape == shape and rec.slipping[d].dtype == bool
        assert rec.contact[d][i_hold].any()
    assert abs(rec.object_z[-1] - z0) < 1e-3               # put back on the table


def test_fa_ii_band_transients_in_the_contact_forces(rec):
    """What the noise-free contact forces put into the FA-II band (245-375 Hz).

    Table contact (an impact) tens of mN; the lift-off (the object's jerk step when
    the table lets go) tens of µN, more than twice the smooth loading before it (the
    band-pass's response to the force's curvature); the steady hold nothing
    (docs/SIM.md, "Lift-off and impact transients").
    """
    from dexgrip_ros.sim.transients import band_pass

    t = {n: (a, b) for n, a, b in rec.events}
    lo = t["liftoff"][0]

    def peak(x, a, b):
        m = (rec.t >= a) & (rec.t < b)
        return float(np.sqrt((x[m] ** 2).sum(axis=1)).max())

    for d in ("thumb", "finger"):
        f = np.column_stack([rec.contact_normal_n[d], rec.contact_tangential_n[d]])
        bp = band_pass(f - f[0])
        table = peak(bp, t["table_contact"][0] - 0.005, t["table_contact"][0] + 0.02)
        hold = peak(bp, t["slip"][1] + 0.15, t["hold"][1] - 0.02)
        lift = peak(bp, lo, lo + 0.02)
        loading = peak(bp, t["loading"][0], lo)
        assert table > 0.02
        assert hold < 1e-6
        assert lift > 2 * loading
        assert lift > 100 * hold


def test_same_ratio_reproduces_thesis():
    res = run_same_ratio((0.5, 0.7, 0.9), mass_kg=0.2)
    lifted = {r["mu"]: r["lifted"] for r in res["runs"]}
    assert lifted == {0.5: False, 0.7: True, 0.9: True}
    slid = res["runs"][0]
    assert slid["max_slip_fraction"] == 1.0 and slid["max_height_m"] < 1e-4


def test_scripted_lift_refuses_a_grip_beyond_the_actuators_before_stepping():
    """2 kg of silk needs 54.6 N of grip at the load peak: refused up front."""
    from dexgrip_ros.control.scripted import check_grip_feasible
    from dexgrip_ros.core.materials import load_materials
    from dexgrip_ros.core.objects import ObjectSpec
    from dexgrip_ros.errors import UserError

    silk = load_materials()["silk"]
    assert check_grip_feasible(ObjectSpec(material=silk, mass_kg=0.2)) < 50.0
    with pytest.raises(UserError, match="needs 54.6 N of grip"):
        scripted_lift(spec=ObjectSpec(material=silk, mass_kg=2.0))
