"""Friction, in-grasp protocol, the data: trials through the preload, features, cache.

What the phase controller has when it must choose a grip for loading: the spikes of
both digits during the preload's friction window (``control/preload.py``). Every
trial is a grasp of a box in :class:`~dexgrip_ros.sim.world.GripperWorld`, driven tick
by tick exactly as the controller drives it: each control tick is ``samples_per_tick``
physics steps with one held :class:`~dexgrip_ros.core.command.GripCommand` whose grip
is :meth:`Preload.update`'s answer to the previous tick's taxels (load force 0, arm
still). The skin is sim_node's with the graph's 0.2 mN tactile sensor
(``sensor_noise_n``, seeded per trial), the spikes are
:meth:`AfferentPopulation.process` of each tick's taxel block per digit, as
afferent_node computes them (one population per digit, seeded per trial). Trials
vary the face materials (thumb and finger on different mu in part of them), the
mass, the box size and the faces' taper. Every face's kinetic friction is below its
static one, as in every material of config/materials.yaml (mu_d = 0.80-0.90 mu_s): mu_d =
share x mu_s, the share drawn per face from ``mu_dynamic_share`` (0.8-1.0, the loop slip
dataset's range). The target is the static mu, the one the controller needs.

Patterns: one per digit and trial, from the window's ticks c+1 .. c+W. Raw features
per tick of the window and radius ring from the pad's apex (ring k: k - 1/2 <= r /
pitch < k + 1/2, k < ``rings``): spike counts of every class (FA-I, SA-I, FA-II, SA-II),
then the taxel forces at the tick's last sample (sum of normal force, sum of |shear|),
ring-major per tick. The model's ``inputs`` parameter picks the sources it reads
(:func:`select`); the run-time estimator computes the same spike counts from the
window's SpikeBlocks (:func:`spike_counts`).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import datasets

PROTOCOL = "grasp"
N_CLASSES = 4
CLASS_KEYS = ("FA_I", "SA_I", "FA_II", "SA_II")
FORCE_KEYS = ("P", "Q")
SOURCES = CLASS_KEYS + FORCE_KEYS

#: Default generating parameters (the trial grid) and the input parameters.
GRASP: dict[str, Any] = {
    "task": "friction", "protocol": PROTOCOL,
    "seed": 0,
    # one trial per (mu_thumb, mu_finger pair, mass, size, angle) combination drawn below
    "mu": [0.1, 1.3, 0.05],                 # grid of face mu (inclusive)
    "mass_kg": [0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0],
    # box sizes (x, grip width y, height z), m
    "sizes_m": [[0.05, 0.04, 0.08], [0.04, 0.03, 0.06], [0.06, 0.06, 0.10],
                [0.03, 0.05, 0.07]],
    "angles_deg": [-20.0, -10.0, 0.0, 10.0, 20.0],
    "trials_per_mu": 48,                     # trials whose thumb mu is that grid value
    "different_share": 0.4,                  # of them: finger face on another mu
    # kinetic friction per face: mu_d = share x mu_s, the share drawn per face from this
    # range (the loop slip dataset's, loopdata ``mu_dynamic_share``; the catalogue's
    # materials have 0.80-0.90); the target stays mu_s
    "mu_dynamic_share": [0.8, 1.0],
    "rings": 10,
    "preload": None,                         # None: PreloadParams() (stored resolved)
    "max_ticks": 200,
    # the tactile sensor's noise (N): the 0.2 mN of the node graph's sim_node and of the
    # loop slip model's lifts (loopdata ``sensor_noise_n``), so every network of the
    # graph reads one sensor
    "sensor_noise_n": 2e-4,                  # = sim.skin.SENSOR_NOISE_N (a test says so)
}


# ------------------------------------------------------------------ features
def preload_params(params: dict[str, Any]):
    from dexgrip_ros.control.preload import PreloadParams

    return PreloadParams(**params["preload"]) if params.get("preload") else PreloadParams()


def unit_rings(x_m: np.ndarray, y_m: np.ndarray, pitch_m: float, rings: int) -> np.ndarray:
    """Ring of every unit (-1: outside ``rings``) from its receptive-field centre."""
    r = np.hypot(np.asarray(x_m, np.float64), np.asarray(y_m, np.float64)) / float(pitch_m)
    k = np.rint(r).astype(np.int64)
    k[k >= rings] = -1
    return k


def unit_channels(unit_class: np.ndarray, x_m: np.ndarray, y_m: np.ndarray, pitch_m: float,
                  rings: int) -> np.ndarray:
    """Channel class * rings + ring of every unit (-1: outside the rings)."""
    cls = np.asarray(unit_class).astype(np.int64)
    if cls.size and (cls.min() < 0 or cls.max() >= N_CLASSES):
        raise UserError(f"unexpected unit table: class codes must be 0..{N_CLASSES - 1}")
    k = unit_rings(x_m, y_m, pitch_m, rings)
    return np.where(k >= 0, cls * rings + k, -1)


def taxel_rings(rows: int, cols: int, rings: int) -> np.ndarray:
    """Ring of every taxel of a rows x cols grid centred on the apex (-1: outside)."""
    yy, xx = np.meshgrid(np.arange(rows) - (rows - 1) / 2, np.arange(cols) - (cols - 1) / 2,
                         indexing="ij")
    k = np.rint(np.hypot(xx, yy)).astype(np.int64).ravel()
    k[k >= rings] = -1
    return k


def spike_counts(blocks: Sequence[Any], channels: np.ndarray, n_channels: int) -> np.ndarray:
    """Spike counts per channel of each block (tick): [len(blocks), n_channels]."""
    out = np.zeros((len(blocks), n_channels))
    for i, b in enumerate(blocks):
        ch = channels[b.unit_index]
        ch = ch[ch >= 0]
        out[i] = np.bincount(ch, minlength=n_channels)[:n_channels]
    return out


def force_rings(normal: np.ndarray, shear_x: np.ndarray, shear_y: np.ndarray,
                ring: np.ndarray, rings: int) -> np.ndarray:
    """Sum of normal force and of |shear| per ring of one sample [rows, cols]: [2, rings]."""
    p = np.asarray(normal, np.float64).ravel()
    q = np.hypot(np.asarray(shear_x, np.float64).ravel(), np.asarray(shear_y, np.float64).ravel())
    ok = ring >= 0
    return np.stack([np.bincount(ring[ok], p[ok], rings), np.bincount(ring[ok], q[ok], rings)])


def n_raw(params: dict[str, Any], window: int) -> int:
    return window * (N_CLASSES + 2) * params["rings"]


def raw_names(params: dict[str, Any], window: int) -> list[str]:
    R = params["rings"]
    return [f"{s}[r={k}]@t{t + 1}" for t in range(window) for s in SOURCES for k in range(R)]


def select(raw: np.ndarray, inputs: dict[str, Any], rings: int, window: int) -> np.ndarray:
    """The model's inputs from raw features [P, window * 6 * rings].

    ``inputs``: ``sources`` (names of :data:`SOURCES`), ``ticks`` ([first, last] of the
    window, 1-based inclusive), ``compress`` (ticks summed per interval, spikes; forces
    keep the interval's last tick), ``log`` (log1p of the spike counts).
    """
    raw = np.asarray(raw, np.float64).reshape(raw.shape[0], window, len(SOURCES), rings)
    t0, t1 = inputs["ticks"]
    part = raw[:, t0 - 1:t1]
    c = int(inputs.get("compress", 1))
    n = part.shape[1] // c
    part = part[:, :n * c].reshape(part.shape[0], n, c, len(SOURCES), rings)
    cols = []
    for s in inputs["sources"]:
        j = SOURCES.index(s)
        if s in FORCE_KEYS:
            v = part[:, :, -1, j]
        else:
            v = part[:, :, :, j].sum(axis=2)
            if inputs.get("log"):
                v = np.log1p(v)
        cols.append(v.reshape(v.shape[0], -1))
    return np.concatenate(cols, axis=1)


# ------------------------------------------------------------------ trials
def trial_conditions(params: dict[str, Any]) -> list[dict[str, Any]]:
    """Every trial's conditions (seeded by the set's seed): thumb mu on the grid.

    Each face's kinetic friction is mu_d = share x mu, the share drawn per face and trial
    from ``mu_dynamic_share`` by a generator of its own (so the faces' mu, the masses,
    sizes and angles are those of the same seed without it).
    """
    mus = datasets.mu_values(params)
    lo, hi = (float(v) for v in params["mu_dynamic_share"])
    if not 0.0 < lo <= hi <= 1.0:
        raise UserError(f"grasp dataset: mu_dynamic_share must be 0 < low <= high <= 1, "
                        f"got {params['mu_dynamic_share']}")
    rng = np.random.default_rng(np.random.SeedSequence([int(params["seed"]), 11]))
    rng_d = np.random.default_rng(np.random.SeedSequence([int(params["seed"]), 13]))
    out = []
    for mu in mus:
        others = mus[np.abs(mus - mu) > 1e-9]
        for _ in range(int(params["trials_per_mu"])):
            diff = rng.uniform() < params["different_share"] and others.size > 0
            mu_f = float(rng.choice(others)) if diff else float(mu)
            swap = diff and rng.uniform() < 0.5          # the odd mu on either digit
            mu_t, mu_f = (mu_f, float(mu)) if swap else (float(mu), mu_f)
            k = len(out)
            share_t, share_f = rng_d.uniform(lo, hi, 2)
            out.append({"k": k, "mu_thumb": round(mu_t, 6), "mu_finger": round(mu_f, 6),
                        "mu_dynamic_thumb": round(float(mu_t * share_t), 4),
                        "mu_dynamic_finger": round(float(mu_f * share_f), 4),
                        "mass_kg": float(rng.choice(params["mass_kg"])),
                        "size": int(rng.integers(len(params["sizes_m"]))),
                        "angle_deg": float(rng.choice(params["angles_deg"])),
                        "seed": int(params["seed"]) * 100000 + k})
    return out


def spec_of(cond: dict[str, Any], params: dict[str, Any]):
    from dexgrip_ros.core.materials import Material
    from dexgrip_ros.core.objects import ObjectSpec

    def face(d: str) -> Material:
        mu, mu_d = cond[f"mu_{d}"], cond[f"mu_dynamic_{d}"]
        return Material.uniform(mu, f"mu={mu:g}/{mu_d:g}", mu_dynamic=mu_d)

    return ObjectSpec(size_m=tuple(params["sizes_m"][cond["size"]]),
                      material=face("thumb"), material_finger=face("finger"),
                      mass_kg=cond["mass_kg"], surface_angle_deg=cond["angle_deg"],
                      name=f"grasp-{cond['k']}")


def run_preload(cond: dict[str, Any], params: dict[str, Any], samples_per_tick: int = 10):
    """The trial's grasp through the preload: per digit the window's taxel and spike blocks.

    Returns (taxels, spikes, pops, info): ``taxels[d]`` / ``spikes[d]`` the TaxelBlocks /
    SpikeBlocks of the window's ticks c+1 .. c+W in order, ``pops[d]`` the digit's
    population (its unit table), ``info`` the contact tick and the preload's state.
    """
    from dexgrip_ros.afferents.model import AfferentPopulation
    from dexgrip_ros.control.preload import DONE, Preload
    from dexgrip_ros.core.command import GripCommand
    from dexgrip_ros.core.constants import DIGITS
    from dexgrip_ros.core.sensing import TaxelBlock
    from dexgrip_ros.sim.skin import SkinConfig
    from dexgrip_ros.sim.world import GripperWorld

    seed = int(cond["seed"])
    pre = Preload(preload_params(params))
    world = GripperWorld(skin=SkinConfig(noise_n=float(params["sensor_noise_n"])),
                         seed=datasets.trial_seed(cond["mu_thumb"], seed, 0))
    try:
        world.reset(spec_of(cond, params))
        cfg = world.skin_cfg
        shape = (samples_per_tick, cfg.rows, cfg.cols)
        pops = {d: AfferentPopulation(cfg.rows, cfg.cols, pitch_m=cfg.pitch_m, dt=world.dt,
                                      seed=datasets.trial_seed(cond["mu_thumb"], seed, 1 + j))
                for j, d in enumerate(DIGITS)}
        forces = np.zeros((samples_per_tick, 3, len(DIGITS), cfg.rows * cfg.cols), np.float32)
        grip = pre.first_command()
        hist: dict[str, list] = {d: [] for d in DIGITS}
        truth: list[tuple] = []      # simulator ground truth per tick (scoring only)
        for tick in range(int(params["max_ticks"])):
            cmd = GripCommand(grip_force_n=grip)
            first = world.t + world.dt
            for i in range(samples_per_tick):
                r = world.step(cmd)
                forces[i] = r.taxel_forces
            sf = r.slip_fraction
            truth.append((float(r.object_position[2]), *(float(sf[d]) for d in DIGITS)))
            blocks = {}
            for j, d in enumerate(DIGITS):
                f = forces[:, :, j]
                blocks[d] = TaxelBlock(d, tick, first, cfg.pitch_m, world.dt,
                                       f[:, 0].reshape(shape).copy(),
                                       f[:, 1].reshape(shape).copy(),
                                       f[:, 2].reshape(shape).copy())
                sp = pops[d].process(blocks[d].normal_n, blocks[d].shear_x_n,
                                     blocks[d].shear_y_n, t0=first)
                hist[d].append((blocks[d], sp))
            grip = pre.update(tick, blocks)
            if pre.finished:
                break
        if pre.state != DONE:
            raise UserError(f"grasp trial {cond['k']}: preload ended '{pre.state}' "
                            f"after {tick + 1} ticks")
        a, b = pre.window
        taxels = {d: [h[0] for h in hist[d][a:b + 1]] for d in DIGITS}
        spikes = {d: [h[1] for h in hist[d][a:b + 1]] for d in DIGITS}
        tr = np.asarray(truth)
        info = {"contact_tick": pre.contact_tick, "window": [a, b],
                # ground truth, for analysis only: the object's rise over the window (mm)
                # and each digit's largest slipping share at a window tick's end
                "object_dz_mm": float((tr[b, 0] - tr[a - 1, 0]) * 1e3),
                "slip_max": [float(tr[a:b + 1, 1 + j].max()) for j in range(len(DIGITS))]}
        return taxels, spikes, pops, info
    finally:
        world.close()


def digit_raw(taxels: Sequence[Any], spikes: Sequence[Any], units, pitch_m: float,
              params: dict[str, Any]) -> np.ndarray:
    """One digit's raw features from its window's taxel and spike blocks."""
    R = params["rings"]
    cls, x, y = (units.unit_class, units.x_m, units.y_m) if hasattr(units, "unit_class") \
        else (units["cls"], units["x_m"], units["y_m"])
    ch = unit_channels(cls, np.float32(x), np.float32(y), pitch_m, R)
    counts = spike_counts(spikes, ch, N_CLASSES * R).reshape(len(spikes), N_CLASSES, R)
    rows, cols = taxels[0].normal_n.shape[1:]
    ring = taxel_rings(rows, cols, R)
    f = np.stack([force_rings(t.normal_n[-1], t.shear_x_n[-1], t.shear_y_n[-1], ring, R)
                  for t in taxels])
    return np.concatenate([counts, f], axis=1).reshape(-1)


def grasp_trial(params: dict[str, Any], cond: dict[str, Any]) -> dict[str, Any]:
    """Trial ``cond``: one pattern per digit (raw features, the face's mu)."""
    from dexgrip_ros.core.constants import DIGITS

    taxels, spikes, pops, info = run_preload(cond, params)
    X = np.stack([digit_raw(taxels[d], spikes[d], pops[d].units, pops[d].pitch_m, params)
                  for d in DIGITS])
    y = np.array([cond["mu_thumb"], cond["mu_finger"]], np.float32)
    return {"X": X.astype(np.float32), "y": y, "digit": np.arange(2, dtype=np.int8),
            "info": info}


def _run(job):
    params, cond = job
    return cond["k"], grasp_trial(params, cond)


def code_version() -> str:
    h = hashlib.sha256(datasets.code_version().encode())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()[:16]


def generate(params: dict[str, Any], jobs: int | None = None) -> datasets.Dataset:
    """Simulate every trial of ``params`` in ``jobs`` processes (progress bar)."""
    conds = trial_conditions(params)
    work = [(params, c) for c in conds]
    n = len(work)
    jobs = max(1, min(jobs or 2, 2, n))
    parts = datasets.run_trials(_run, work, jobs, "friction grasp dataset", chunksize=2)
    W = preload_params(params).window_ticks
    trial = np.repeat(np.arange(n, dtype=np.int32), 2)
    trials = {"mu": np.array([c["mu_thumb"] for c in conds]),
              "mu_finger": np.array([c["mu_finger"] for c in conds]),
              "mu_dynamic": np.array([c["mu_dynamic_thumb"] for c in conds]),
              "mu_dynamic_finger": np.array([c["mu_dynamic_finger"] for c in conds]),
              "seed": np.array([c["seed"] for c in conds], np.int64),
              "object": np.array([f"box {c['size']} {c['mass_kg']:g} kg {c['angle_deg']:+g} deg"
                                  for c in conds]),
              "protocol": np.array([PROTOCOL] * n),
              "mass_kg": np.array([c["mass_kg"] for c in conds]),
              "size": np.array([c["size"] for c in conds], np.int64),
              "angle_deg": np.array([c["angle_deg"] for c in conds]),
              "contact_tick": np.array([o["info"]["contact_tick"] for o in parts], np.int64),
              "object_dz_mm": np.array([o["info"]["object_dz_mm"] for o in parts]),
              "slip_max_thumb": np.array([o["info"]["slip_max"][0] for o in parts]),
              "slip_max_finger": np.array([o["info"]["slip_max"][1] for o in parts])}
    extra = {"digit": np.concatenate([o["digit"] for o in parts])}
    return datasets.Dataset(np.concatenate([o["X"] for o in parts]),
                            np.concatenate([o["y"] for o in parts]), trial, trials, params,
                            extra, raw_names(params, W))


def default_params() -> dict[str, Any]:
    from dexgrip_ros.control.preload import PreloadParams

    p = json.loads(json.dumps(GRASP))
    p["preload"] = PreloadParams().to_dict()
    return p


def get(params: dict[str, Any] | None = None, directory: Path | None = None,
        jobs: int | None = None, regenerate: bool = True,
        log: Callable[[str], None] | None = None) -> datasets.Dataset:
    """The grasp dataset from the cache, (re)generated when missing or made otherwise."""
    return datasets.get(params or default_params(), directory, jobs, regenerate, log,
                        generator=generate, version=code_version())
