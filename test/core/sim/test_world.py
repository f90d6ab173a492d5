"""The PyBullet world with skin contacts: Coulomb limits, lift condition, consistency."""

import numpy as np
import pytest

from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.materials import Material
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.errors import UserError
from dexgrip_ros.sim.world import LOAD_DAMPING, GripperWorld


@pytest.fixture(scope="module")
def world():
    w = GripperWorld(seed=0)
    yield w
    w.close()


def close_on(world, spec, gf, steps=150, guide=False):
    r = world.reset(spec, vertical_guide=guide)
    for _ in range(steps):
        r = world.step(GripCommand(grip_force_n=gf))
    return r


@pytest.mark.parametrize("mu", [0.2, 0.5, 0.9])
def test_single_digit_gross_slip_at_coulomb_limit(world, mu):
    """A heavy object stays on the table while only the thumb pulls up: a load of
    0.95 mu N is held (the pad stops after an elastic creep), at 1.05 mu N the thumb
    keeps sliding (at the speed its actuator damping allows for the 5 % excess)."""
    gf = 0.5 / mu                       # mu N = 0.5 N for every mu
    speed = {}
    for share in (0.95, 1.05):
        spec = ObjectSpec(material=Material.uniform(mu), mass_kg=2.0)
        close_on(world, spec, gf)
        rel = []
        for i in range(800):
            lf = share * mu * gf * min(1.0, i / 300)
            r = world.step(GripCommand(grip_force_n=gf, load_force_thumb_n=lf))
            rel.append(r.pad_position["thumb"][2] - r.object_position[2])
        speed[share] = (rel[-1] - rel[-201]) / (200 * world.dt)
        assert r.object_table_contact
        assert r.contact_normal_n["thumb"] == pytest.approx(gf, rel=0.02)
    excess = 0.05 * 0.5 / LOAD_DAMPING       # sliding speed the excess load sustains
    assert abs(speed[0.95]) < 0.05 * excess
    assert speed[1.05] == pytest.approx(excess, rel=0.3)


def test_single_digit_load_ramp_slips_at_mu_n(world):
    """Slow load ramp on the thumb alone: the pad starts to run away at mu N."""
    mu, gf, rate = 0.5, 1.0, 0.25
    close_on(world, ObjectSpec(material=Material.uniform(mu), mass_kg=2.0), gf)
    prev, lf_slip = None, None
    for i in range(int(1.5 * mu * gf / rate / world.dt)):
        lf = rate * i * world.dt
        r = world.step(GripCommand(grip_force_n=gf, load_force_thumb_n=lf))
        rel = r.pad_position["thumb"][2] - r.object_position[2]
        if prev is not None and (rel - prev) / world.dt > 1e-3:
            lf_slip = lf
            break
        prev = rel
    assert lf_slip is not None, "thumb never slipped"
    assert lf_slip / (mu * r.contact_normal_n["thumb"]) == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize("share, lifts", [(0.95, True), (1.05, False)])
def test_two_digit_lift_condition(world, share, lifts):
    """Different friction on the two faces: the object lifts iff W <= N (mu1 + mu2).

    As in the thesis's FEM lift the object is guided vertically, otherwise the
    unequal friction forces tilt it."""
    mu1, mu2, gf = 0.4, 0.8, 2.0
    W = share * gf * (mu1 + mu2)
    spec = ObjectSpec(material=Material.uniform(mu1), material_finger=Material.uniform(mu2),
                      mass_kg=W / 9.81)
    r = close_on(world, spec, gf, guide=True)
    z0 = r.object_position[2]
    n_ramp = 300
    for i in range(600):
        k = min(1.0, i / n_ramp)
        r = world.step(GripCommand(grip_force_n=gf, load_force_thumb_n=1.15 * mu1 * gf * k,
                                   load_force_finger_n=1.15 * mu2 * gf * k))
    rise = r.object_position[2] - z0
    if lifts:
        assert rise > 2e-3 and not r.object_table_contact
    else:
        assert rise < 2e-4 and r.object_table_contact


def test_taxel_forces_match_bullet_contact(world):
    """Steady contact: taxel normals add up to the contact force Bullet integrates, which
    balances the actuator; Bullet's own table contact carries the rest of the weight."""
    spec = ObjectSpec(material=Material.uniform(0.8), mass_kg=0.2)
    gf, lf = 3.0, 0.4
    close_on(world, spec, gf)
    for _ in range(400):
        r = world.step(GripCommand(grip_force_n=gf, load_force_thumb_n=lf,
                                   load_force_finger_n=lf))
    up = 0.0
    for d in ("thumb", "finger"):
        taxel_sum = r.taxels[d].normal_n.sum()
        assert taxel_sum == pytest.approx(r.contact_normal_n[d], rel=1e-4)   # float32
        q = r.contact_tangential_n[d]
        assert r.taxels[d].shear_x_n.sum() == pytest.approx(q[0], rel=1e-4)
        assert q[0] == pytest.approx(-lf, rel=0.05)   # friction holds the load
        assert r.contact_normal_n[d] == pytest.approx(gf, rel=0.05)
        up -= r.wrench[d].force[2]   # the object gets minus the force on the digit
    assert r.object_table_contact
    assert r.table_normal_n + up == pytest.approx(spec.weight_n, rel=0.05)
    assert r.table_normal_n == pytest.approx(spec.weight_n - 2 * lf, rel=0.05)


def test_step_before_reset_and_bad_command():
    with pytest.raises(UserError, match="dt must be in"):
        GripperWorld(dt=5e-3)
    w = GripperWorld()
    try:
        with pytest.raises(UserError, match="before reset"):
            w.step(GripCommand())
        w.reset(ObjectSpec())
        with pytest.raises(UserError, match="finite"):
            w.step(GripCommand(grip_force_n=float("nan")))
        w.step(GripCommand(grip_force_n=1.0))   # still usable afterwards
    finally:
        w.close()


def test_a_tick_checks_its_command_once_before_any_step():
    """TickSamples.run validates the tick's command, then steps with validated=True:
    a bad command runs no step at all (and a good one runs them all)."""
    from dexgrip_ros.sim.ticks import TickSamples

    w = GripperWorld()
    try:
        w.reset(ObjectSpec())
        ticks = TickSamples(w, 10)
        with pytest.raises(UserError, match="grip_force_n must be finite"):
            ticks.run(GripCommand(grip_force_n=float("nan")))
        with pytest.raises(UserError, match="exceeds"):
            ticks.run(GripCommand(load_force_thumb_n=80.0))
        assert (w.steps, w.t) == (0, 0.0)
        ticks.run(GripCommand(grip_force_n=1.0))
        assert w.steps == 10
    finally:
        w.close()


def test_world_deterministic():
    out = []
    for seed in (1, 1, 2):
        w = GripperWorld(seed=seed)
        try:
            w.reset(ObjectSpec())
            for _ in range(120):
                r = w.step(GripCommand(grip_force_n=1.0))
            out.append((r.taxels["thumb"].normal_n.copy(), r.object_position.copy()))
        finally:
            w.close()
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    assert not np.array_equal(out[0][0], out[2][0])


@pytest.mark.parametrize("alpha_deg", [-20.0, 20.0])
def test_tapered_face_follows_thesis_force_relations(world, alpha_deg):
    """§2.12: on a face tilted by alpha, NF = HF cos a - VF sin a, TF = HF sin a +
    VF cos a, so a digit pushing with HF slips at VF / HF = (mu cos a - sin a) /
    (cos a + mu sin a).  Thumb alone, heavy object: held at 0.95 x, slides at 1.05 x."""
    import math

    mu, hf = 0.6, 1.0
    a = math.radians(alpha_deg)
    ratio = (mu * math.cos(a) - math.sin(a)) / (math.cos(a) + mu * math.sin(a))
    speed = {}
    for share in (0.95, 1.05):
        spec = ObjectSpec(material=Material.uniform(mu), mass_kg=3.0, surface_angle_deg=alpha_deg)
        close_on(world, spec, hf, steps=200)
        rel = []
        for i in range(800):
            vf = share * ratio * hf * min(1.0, i / 300)
            r = world.step(GripCommand(grip_force_n=hf, load_force_thumb_n=vf))
            rel.append(r.pad_position["thumb"][2] - r.object_position[2])
        assert r.contact_normal_n["thumb"] == pytest.approx(
            hf * math.cos(a) - vf * math.sin(a), rel=0.01)
        speed[share] = (rel[-1] - rel[-201]) / (200 * world.dt)
    assert abs(speed[0.95]) < 2e-5
    assert speed[1.05] > 5e-4


@pytest.mark.parametrize("mass, grip", [(0.01, 50.0), (0.02, 5.0), (5.0, 50.0)])
def test_contact_stable_over_the_command_range(world, mass, grip):
    """Explicit skin-Bullet coupling at 1 kHz: light and heavy objects, up to 50 N."""
    world.reset(ObjectSpec(mass_kg=mass, material=Material.uniform(0.8)))
    n = []
    for _ in range(500):
        r = world.step(GripCommand(grip_force_n=grip))
        n.append(r.contact_normal_n["thumb"])
    assert np.std(n[-100:]) < 0.01 * grip
    assert n[-1] == pytest.approx(grip, rel=0.01)
    assert np.all(np.abs(r.object_position[:2]) < 0.005)


def test_the_world_rebuilds_its_client_instead_of_hoarding_shapes(monkeypatch):
    """Bullet frees no shape while its client lives: the cache is bounded by a rebuild."""
    import dexgrip_ros.sim.world as world_mod

    monkeypatch.setattr(world_mod, "MAX_CACHED_SHAPES", 3)
    rebuilds = []
    real = GripperWorld._reconnect
    monkeypatch.setattr(GripperWorld, "_reconnect", lambda self: (rebuilds.append(1), real(self)))
    with GripperWorld() as w:
        for k in range(5):
            w.reset(ObjectSpec(size_m=(0.05 + 0.002 * k, 0.04, 0.08)))
            assert len(w._shapes) <= 3
        w.reset(ObjectSpec(size_m=(0.05 + 0.008, 0.04, 0.08)))   # cached: no rebuild
        assert len(rebuilds) == 1                       # rebuilt once, when the bound was hit
        for _ in range(300):
            r = w.step(GripCommand(grip_force_n=2.0))
        assert r.contact_normal_n["thumb"] == pytest.approx(2.0, rel=0.02)   # physics intact


def test_the_world_rebuilds_its_client_after_a_bounded_number_of_bodies(monkeypatch):
    """Bullet keeps ~0.9 kB per body created on a client: resets of one cached shape
    rebuild the client after MAX_BODIES_PER_CLIENT bodies, and the lift after the
    rebuild is the lift of a fresh world (issue 12's reset RSS growth)."""
    import dexgrip_ros.sim.world as world_mod

    monkeypatch.setattr(world_mod, "MAX_BODIES_PER_CLIENT", 4)
    spec = ObjectSpec(surface_angle_deg=5.0)

    def lift(w):
        w.reset(spec)
        return np.array([w.step(GripCommand(grip_force_n=2.0)).taxel_forces for _ in range(60)])

    with GripperWorld() as fresh:
        reference = lift(fresh)
    with GripperWorld() as w:
        for _ in range(9):
            w.reset(spec)
            assert 1 <= w._bodies <= 4                  # rebuilt every 4 bodies
        np.testing.assert_array_equal(lift(w), reference)


def test_tapered_shapes_leak_no_python_objects():
    """PyBullet keeps two references to the vertex lists a mesh shape is made from: the
    world hands it the same lists every time, so new tapered shapes leave no objects."""
    import gc
    import tracemalloc

    with GripperWorld() as w:
        w.reset(ObjectSpec(surface_angle_deg=1.0))
        gc.collect()
        tracemalloc.start()
        try:
            before = tracemalloc.take_snapshot()
            for k in range(200):
                w.reset(ObjectSpec(surface_angle_deg=2.0 + 0.05 * k))
            w._reconnect()           # the shape cache (bounded) goes: what stays is leaked
            gc.collect()
            after = tracemalloc.take_snapshot()
        finally:
            tracemalloc.stop()
    world_file = world_mod_file()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename")
                if s.traceback[0].filename == world_file)
    assert grown < 200 * 20        # bytes; fresh vertex lists: ~930 bytes per shape


def world_mod_file() -> str:
    import dexgrip_ros.sim.world as world_mod

    return world_mod.__file__
