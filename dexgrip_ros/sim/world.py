"""The gripper world: PyBullet rigid-body dynamics plus the taxel skin contact model.

Layout (world frame, metres): a table top at z = 0; an object resting on it, grip
axis along y; a hand on a Cartesian arm (three velocity-controlled prismatic
joints x, y, z) carrying two opposed digits, the thumb on the -y side and the
finger on the +y side.  Each digit has a prismatic joint along the vertical (load
force, force-controlled, gravity-compensated) and one along the grip axis (grip
force, force-controlled); both with viscous actuator damping and soft end stops.

Fingertip contact is computed by the skin model, not by Bullet: each step the pad
sphere's indentation into the object's grip face and the tangential displacement
of the pad relative to the face are read from the Bullet state, the skin model
(:mod:`dexgrip_ros.sim.skin`) turns them into a normal force, a tangential
friction force (Coulomb limited per taxel) and a torsional friction moment, and
exactly those forces are applied in Bullet to the object and (reversed) to the
pad links.  Bullet itself handles the object-table contact.  So the taxel
forces are by construction the contact forces Bullet integrates, and friction
per fingertip contact is exactly the material's mu (no product rule).

A step runs in named stages (:meth:`GripperWorld.step`): skin, torsion, wrench
split, actuators (the numeric ones compiled, :mod:`dexgrip_ros.sim.kernels`), the
forces into Bullet, the Bullet step, the Bullet state and its contact geometry,
readout. Bullet is called the fewest times a step allows: three state queries
(object pose, object velocity, the pad and hand link states in one call), the
object-table contact points, one force per pad in contact and two for the object,
the four digit actuator forces in one call, the arm's targets only when they change.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.constants import DIGITS, GRAVITY_MPS2
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.core.sensing import Wrench
from dexgrip_ros.errors import UserError
from dexgrip_ros.sim import kernels
from dexgrip_ros.sim.skin import SkinConfig, TaxelFrame, TaxelSkin

# Geometry and mechanics of the model hand: design values of this simulator (a
# human-scale two-digit hand), not measured; the tests' closed-form checks hold for any.
Y_OPEN = 0.1            # m, pad-centre distance from the hand axis with the grip joint at 0
APPROACH_GAP_M = 0.004  # m, pad-to-face gap after reset
Z_TRAVEL_M = 0.03       # m, vertical joint travel either way
PAD_LINK_MASS = 0.03    # kg, a digit's moving mass along the grip axis (pad and its link;
                        # of the order of a distal phalanx with its share of the finger)
Z_LINK_MASS = 0.02      # kg, the vertical joint's link
ARM_LINK_MASS = 1.0     # kg, each Cartesian arm link (velocity-controlled: not felt)
ARM_MAX_FORCE_N = 2000.0  # N, the arm motors' force limit: far above every contact
                          # force (<= 2 x 50 N), so the arm follows its velocity command
GRIP_DAMPING = 10.0     # N s/m, actuator damping along the grip axis
LOAD_DAMPING = 10.0     # N s/m, along the vertical
OPEN_SPEED = 0.05       # m/s, opening speed when the grip force command is 0
LIMIT_K = 2.0e4         # N/m, soft end stops' stiffness
STOP_DAMPING = 20.0     # N s/m, soft end stops' damping (on top of the actuator's)
TABLE_MU = 0.5          # object-table friction (object 0.5 x table 1.0: Bullet multiplies)
TABLE_FRICTION = 1.0    # the table's own Bullet lateralFriction
TABLE_HALF_M = (0.3, 0.3, 0.02)   # m, table half extents (top at z = 0)
NORMAL_ZETA = 0.5       # cap on the damping ratio of the fingertip normal contact
DT_MIN, DT_MAX = 1e-4, 2e-3   # s, stable step range of the explicit skin-Bullet coupling
SOLVER_RESIDUAL = 1e-12  # Bullet solver residual at which it may stop iterating
#: Half the lever arm (m) of the force couple that applies the torque on the object:
#: any length gives the same torque; 1 cm keeps the couple's forces of the order of
#: the contact forces (a lever much shorter than the object would make them large).
COUPLE_HALF_ARM_M = 0.01
#: Distinct object shapes a world keeps before it rebuilds its PyBullet client. Bullet
#: frees no collision shape while the client lives (removeCollisionShape refuses one
#: that a removed body used), about 3.5 kB each: a stream of resets with ever new
#: sizes would grow without bound. A rebuild costs one reset's time, once per 256.
MAX_CACHED_SHAPES = 256
#: Object bodies a world creates before it rebuilds its PyBullet client. Bullet keeps
#: about 0.9 kB of native memory for every body created and removed while the client
#: lives (measured: createMultiBody + removeBody of one cached box shape, 5000 cycles,
#: PyBullet 3.2.7; a disconnect frees it), and every scene reset creates one: without a
#: bound a node serving resets grows without limit even when the shape is always the
#: same. 1000 bodies bound it at about 1 MB; a rebuild (about 0.1 s) per 1000 resets.
MAX_BODIES_PER_CLIENT = 1000

# Indices into StepResult.values (kernels.R_* then the skin's sums, per digit).
V_CENTRE, V_ORN, V_PADS, V_HAND, V_WRENCH = (kernels.R_CENTRE, kernels.R_ORN, kernels.R_PADS,
                                             kernels.R_HAND, kernels.R_WRENCH)
V_SKIN = kernels.N_RES   # then per digit: normal, tangential x, y, contact radius, slip share
N_SKIN_SUMS = 5


class StepResult:
    """The world's state after one step; its arrays are fresh every step (safe to keep).

    Stored packed, one copy per step: ``taxel_forces`` (3, digit, taxel) normal,
    shear x, shear y (N, taxel frame); ``taxel_flags`` (2, digit, taxel) contact,
    slipping (ground truth); ``values`` the object's centre (m, world) and
    orientation (xyzw), pad and hand positions, per digit the wrench of the object on
    it and the skin's totals (``V_*`` indices). The per-digit views below are made on
    first access, so a recorder that copies the packed arrays pays for none of them.
    """

    __slots__ = ("t", "taxel_forces", "taxel_flags", "values", "object_table_contact",
                 "table_normal_n", "_grid", "_taxels")

    def __init__(self, t: float, taxel_forces: np.ndarray, taxel_flags: np.ndarray,
                 values: np.ndarray, object_table_contact: bool, table_normal_n: float,
                 grid: tuple[int, int]):
        self.t = t
        self.taxel_forces = taxel_forces
        self.taxel_flags = taxel_flags
        self.values = values
        self.object_table_contact = object_table_contact   # the table pushes on the object
        self.table_normal_n = table_normal_n               # Bullet's object-table normal force
        self._grid = grid
        self._taxels = None

    @property
    def taxels(self) -> dict[str, TaxelFrame]:
        """Per digit the taxel arrays (rows, cols)."""
        if self._taxels is None:
            f, g, shape = self.taxel_forces, self.taxel_flags, self._grid
            self._taxels = {d: TaxelFrame(f[0, j].reshape(shape), f[1, j].reshape(shape),
                                          f[2, j].reshape(shape), g[0, j].reshape(shape),
                                          g[1, j].reshape(shape))
                            for j, d in enumerate(DIGITS)}
        return self._taxels

    @property
    def wrench(self) -> dict[str, Wrench]:
        """Per digit the force and torque of the object on it (world, about the pad)."""
        v = self.values
        return {d: Wrench(v[V_WRENCH + 6 * j:V_WRENCH + 6 * j + 3],
                          v[V_WRENCH + 6 * j + 3:V_WRENCH + 6 * j + 6])
                for j, d in enumerate(DIGITS)}

    @property
    def object_position(self) -> np.ndarray:
        """Geometric centre of the object (m, world)."""
        return self.values[V_CENTRE:V_CENTRE + 3]

    @property
    def object_orientation(self) -> np.ndarray:
        """Quaternion xyzw."""
        return self.values[V_ORN:V_ORN + 4]

    def _skin(self, j: int, col: int) -> float:
        return float(self.values[V_SKIN + N_SKIN_SUMS * j + col])

    @property
    def contact_normal_n(self) -> dict[str, float]:
        """Total normal force per digit (N; the skin's = the one Bullet integrates)."""
        return {d: self._skin(j, kernels.S_FN) for j, d in enumerate(DIGITS)}

    @property
    def contact_tangential_n(self) -> dict[str, np.ndarray]:
        """Tangential force of the face on each pad (N; x, y in the taxel frame)."""
        v = self.values
        return {d: v[V_SKIN + N_SKIN_SUMS * j + 1:V_SKIN + N_SKIN_SUMS * j + 3]
                for j, d in enumerate(DIGITS)}

    @property
    def slip_fraction(self) -> dict[str, float]:
        """Slipping share of contact taxels per digit."""
        return {d: self._skin(j, kernels.S_SLIP) for j, d in enumerate(DIGITS)}

    @property
    def pad_position(self) -> dict[str, np.ndarray]:
        """Pad sphere centres (m, world)."""
        v = self.values
        return {d: v[V_PADS + 3 * j:V_PADS + 3 * j + 3] for j, d in enumerate(DIGITS)}

    @property
    def hand_position(self) -> np.ndarray:
        """The hand's (arm's z link) position (m, world)."""
        return self.values[V_HAND:V_HAND + 3]


def _face_geometry(spec: ObjectSpec) -> dict[str, np.ndarray]:
    """Grip faces in the object's geometric frame.

    Point, outward normal, taxel x/y axes (x up along the face, y = z_pad x x with
    z_pad = -normal), half extents.
    """
    sx, sy, sz = spec.size_m
    a = spec.alpha_rad
    ca, sa = math.cos(a), math.sin(a)
    point = np.array([[0.0, -sy / 2, 0.0], [0.0, sy / 2, 0.0]])
    normal = np.array([[0.0, -ca, sa], [0.0, ca, sa]])
    t1 = np.array([[0.0, sa, ca], [0.0, -sa, ca]])
    t2 = np.cross(-normal, t1)
    half = np.array([sx / 2, sz / (2 * ca)])
    return {"point": point, "normal": normal, "t1": t1, "t2": t2, "half": half}


class GripperWorld:
    """Arm, two force-controlled digits with taxel skins, a table and one object."""

    def __init__(self, skin: SkinConfig | None = None, dt: float = 1e-3, gui: bool = False,
                 seed: int = 0):
        import pybullet as pb

        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and DT_MIN <= dt <= DT_MAX):
            raise UserError(f"GripperWorld: dt must be in [{DT_MIN:g}, {DT_MAX:g}] s "
                            f"(step rate 500 Hz to 10 kHz; the explicit fingertip contact "
                            f"is unstable at coarser steps), got {dt!r}")
        self.skin_cfg = (skin or SkinConfig()).validate()
        self.dt = float(dt)
        self.seed = int(seed)
        self.gui = bool(gui)
        self._pb = pb
        if gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise UserError("GripperWorld: gui=True needs a display (DISPLAY is not set)")
        self.cid = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self.cid < 0:
            raise UserError("GripperWorld: could not connect to PyBullet")
        self.skin = TaxelSkin(self.skin_cfg, n_digits=2, seed=seed)
        self.spec: ObjectSpec | None = None
        self.obj = -1
        self._shapes: dict[tuple, tuple[int, int]] = {}
        self._bodies = 0          # object bodies created on this client
        # The vertex lists handed to every mesh shape (filled in place): PyBullet 3.2.7's
        # createCollisionShape(vertices=...) never releases two references to the vertex
        # sequence and to each vertex, so fresh lists would leak about 0.9 kB of Python
        # objects per tapered shape -- across client rebuilds too. The same 8 lists
        # leak nothing but their reference count.
        self._mesh_vertices = [[0.0, 0.0, 0.0] for _ in range(8)]
        self.t = 0.0
        self.time_physics = 0.0
        self.time_skin = 0.0
        self.steps = 0
        # the step's arrays, allocated once (kernels.* layouts)
        self._st = np.zeros(kernels.N_ST)            # Bullet state read after each step
        self._geo = np.zeros((2, 16))                # contact frames per pad
        self._q = np.zeros(8)                        # digit joint positions and speeds
        self._res = np.zeros(kernels.N_RES)          # result values of the step
        self._tors = np.zeros((2, 3))                # torsion: spin, anchor, sliding
        self._cmd = np.zeros(3)                      # grip, load thumb, load finger (N)
        self._fout = np.zeros(kernels.N_FOUT)        # forces to apply
        self._apply = np.zeros(3, bool)              # thumb pad, finger pad, object
        self._wprm = np.zeros(kernels.N_WPRM)
        self._grid = (self.skin_cfg.rows, self.skin_cfg.cols)
        self._build_static()

    # ----------------------------------------------------------------- build
    def _build_static(self) -> None:
        pb, cid = self._pb, self.cid
        pb.setGravity(0, 0, -GRAVITY_MPS2, physicsClientId=cid)
        # Run the contact solver to convergence: with Bullet's default early exit
        # (residual 1e-7) the object resting on the table jitters by tens of nm at the
        # step rate, which puts 0.1-0.3 mN into the fingertip forces in the FA-II band
        # (245-375 Hz) -- more than a lift-off's transient.  The cost is a few µs a step.
        pb.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0,
                                     solverResidualThreshold=SOLVER_RESIDUAL,
                                     physicsClientId=cid)
        table_col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=TABLE_HALF_M,
                                            physicsClientId=cid)
        table_vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=TABLE_HALF_M,
                                         rgbaColor=[0.6, 0.5, 0.4, 1], physicsClientId=cid) \
            if self.gui else -1
        self.table = pb.createMultiBody(0.0, table_col, table_vis, [0, 0, -TABLE_HALF_M[2]],
                                        physicsClientId=cid)
        pb.changeDynamics(self.table, -1, lateralFriction=TABLE_FRICTION, restitution=0.0,
                          physicsClientId=cid)
        R = self.skin_cfg.radius_m
        pad_vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=R, rgbaColor=[0.9, 0.7, 0.6, 1],
                                       physicsClientId=cid) if self.gui else -1
        small_vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[0.005] * 3,
                                         rgbaColor=[0.3, 0.3, 0.3, 1],
                                         physicsClientId=cid) if self.gui else -1
        X, Y, Z = [1, 0, 0], [0, 1, 0], [0, 0, 1]
        P = self._pb.JOINT_PRISMATIC
        self.hand = pb.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=-1,
            basePosition=[0, 0, 0],
            linkMasses=[ARM_LINK_MASS] * 3 + [Z_LINK_MASS, PAD_LINK_MASS] * 2,
            linkCollisionShapeIndices=[-1] * 7,
            linkVisualShapeIndices=[-1, -1, small_vis, -1, pad_vis, -1, pad_vis],
            linkPositions=[[0, 0, 0]] * 4 + [[0, -Y_OPEN, 0], [0, 0, 0], [0, Y_OPEN, 0]],
            linkOrientations=[[0, 0, 0, 1]] * 7,
            linkInertialFramePositions=[[0, 0, 0]] * 7,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 7,
            linkParentIndices=[0, 1, 2, 3, 4, 3, 6],
            linkJointTypes=[P] * 7,
            linkJointAxis=[X, Y, Z, Z, Y, Z, [0, -1, 0]],
            physicsClientId=cid)
        self.arm_joints = [0, 1, 2]
        self.digit_joints = [3, 4, 5, 6]   # thumb z, thumb grip, finger z, finger grip
        self.pad_links = [4, 6]
        self._result_links = [4, 6, 2]
        for j in range(7):
            pb.changeDynamics(self.hand, j, linearDamping=0.0, angularDamping=0.0,
                              jointDamping=0.0, physicsClientId=cid)
        pb.setJointMotorControlArray(self.hand, self.digit_joints, pb.VELOCITY_CONTROL,
                                     forces=[0.0] * 4, physicsClientId=cid)

    def _reconnect(self) -> None:
        """A fresh PyBullet client with the static scene (frees every cached shape)."""
        self._pb.disconnect(physicsClientId=self.cid)
        self.cid = self._pb.connect(self._pb.GUI if self.gui else self._pb.DIRECT)
        if self.cid < 0:
            raise UserError("GripperWorld: could not reconnect to PyBullet")
        self._shapes.clear()
        self._bodies = 0
        self.obj = -1
        self._build_static()

    def _build_object(self, spec: ObjectSpec) -> None:
        key = (tuple(spec.size_m), spec.surface_angle_deg, tuple(spec.com_offset_m))
        if (key not in self._shapes and len(self._shapes) >= MAX_CACHED_SHAPES) \
                or self._bodies >= MAX_BODIES_PER_CLIENT:
            self._reconnect()
        pb, cid = self._pb, self.cid
        if self.obj >= 0:
            pb.removeBody(self.obj, physicsClientId=cid)
        sx, sy, sz = spec.size_m
        com = np.asarray(spec.com_offset_m, float)
        cached = self._shapes.get(key)   # Bullet never frees shapes: reuse them
        if cached is not None:
            col, vis = cached
        elif spec.surface_angle_deg == 0.0:
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[sx / 2, sy / 2, sz / 2],
                                          collisionFramePosition=(-com).tolist(),
                                          physicsClientId=cid)
            vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[sx / 2, sy / 2, sz / 2],
                                       visualFramePosition=(-com).tolist(),
                                       rgbaColor=[0.3, 0.5, 0.8, 1],
                                       physicsClientId=cid) if self.gui else -1
        else:
            ta = math.tan(spec.alpha_rad)
            verts = self._mesh_vertices
            i = 0
            for z in (-sz / 2, sz / 2):
                w = sy / 2 - z * ta
                for x in (-sx / 2, sx / 2):
                    for y in (-w, w):
                        verts[i][:] = (x - com[0], y - com[1], z - com[2])
                        i += 1
            col = pb.createCollisionShape(pb.GEOM_MESH, vertices=verts, physicsClientId=cid)
            vis = -1
        self._shapes[key] = (col, vis)
        self.obj = pb.createMultiBody(spec.mass, col, vis, (com + [0, 0, sz / 2]).tolist(),
                                      physicsClientId=cid)
        self._bodies += 1
        m = spec.mass
        inertia = [m / 12 * (sy ** 2 + sz ** 2) + m * (com[1] ** 2 + com[2] ** 2),
                   m / 12 * (sx ** 2 + sz ** 2) + m * (com[0] ** 2 + com[2] ** 2),
                   m / 12 * (sx ** 2 + sy ** 2) + m * (com[0] ** 2 + com[1] ** 2)]
        pb.changeDynamics(self.obj, -1, lateralFriction=TABLE_MU, restitution=0.0,
                          spinningFriction=0.0, rollingFriction=0.0,
                          linearDamping=0.0, angularDamping=0.0,
                          localInertiaDiagonal=inertia, physicsClientId=cid)
        g = _face_geometry(spec)
        # grip faces in the object's base (COM) frame: normal, taxel x, y, point
        self._face = np.ascontiguousarray(np.stack(
            [g["normal"], g["t1"], g["t2"], g["point"] - com], axis=1))
        self._com = com.copy()
        mats = spec.face_materials
        self._mu_s = np.array([mats[d].mu_static for d in DIGITS])
        self._mu_d = np.array([mats[d].mu_dynamic for d in DIGITS])
        self._same_mu = bool(np.array_equal(self._mu_s, self._mu_d))
        cfg = self.skin_cfg
        w = self._wprm
        w[kernels.W_RADIUS] = cfg.radius_m
        w[kernels.W_DT] = self.dt
        w[kernels.W_HALF_X], w[kernels.W_HALF_S] = g["half"]
        w[kernels.W_ALPHA] = cfg.normal_damping_s_m
        w[kernels.W_C_HERTZ] = 4.0 / 3.0 * cfg.E_star * math.sqrt(cfg.radius_m)
        w[kernels.W_M_EFF] = PAD_LINK_MASS * spec.mass / (PAD_LINK_MASS + spec.mass)
        w[kernels.W_ZETA] = NORMAL_ZETA
        w[kernels.W_G] = cfg.G
        w[kernels.W_Y_OPEN] = Y_OPEN
        w[kernels.W_COUPLE] = COUPLE_HALF_ARM_M
        w[kernels.W_LIFT_G] = (Z_LINK_MASS + PAD_LINK_MASS) * GRAVITY_MPS2
        w[kernels.W_LOAD_DAMP] = LOAD_DAMPING
        w[kernels.W_GRIP_DAMP] = GRIP_DAMPING
        w[kernels.W_OPEN_SPEED] = OPEN_SPEED
        w[kernels.W_LIMIT_K] = LIMIT_K
        w[kernels.W_STOP_DAMP] = STOP_DAMPING
        w[kernels.W_Z_TRAVEL] = Z_TRAVEL_M

    # ------------------------------------------------------------------ API
    def reset(self, spec: ObjectSpec | None = None, vertical_guide: bool = False) -> StepResult:
        """Spawn ``spec`` (validated) resting on the table; return the initial state.

        The hand opens around the object at mid height; skin state and clock are zeroed.
        ``vertical_guide`` restricts the object to vertical translation (the boundary
        condition of the thesis's FEM lift, §5.3), e.g. to study unequal friction on
        the two faces without the object tilting.
        """
        pb, cid = self._pb, self.cid
        spec = (spec or ObjectSpec()).validate()
        self.spec = spec
        self._build_object(spec)
        if vertical_guide:
            com = (np.asarray(spec.com_offset_m) + [0.0, 0.0, spec.size_m[2] / 2]).tolist()
            pb.createConstraint(self.obj, -1, -1, -1, pb.JOINT_PRISMATIC, [0, 0, 1],
                                [0, 0, 0], com, physicsClientId=cid)
        R = self.skin_cfg.radius_m
        sx, sy, sz = spec.size_m
        self._grip_q0 = Y_OPEN - sy / 2 - R - APPROACH_GAP_M
        self._wprm[kernels.W_GRIP_QMAX] = Y_OPEN - R / 2
        for j, q in zip(self.arm_joints, (0.0, 0.0, sz / 2), strict=True):
            pb.resetJointState(self.hand, j, q, 0.0, physicsClientId=cid)
        for j in self.digit_joints:
            q = self._grip_q0 if j in (4, 6) else 0.0
            pb.resetJointState(self.hand, j, q, 0.0, physicsClientId=cid)
        self.skin.reset()
        sk_in = self.skin.inp
        sk_in[:, kernels.I_MU_S] = self._mu_s
        sk_in[:, kernels.I_MU_D] = self._mu_s if self._same_mu else self._mu_d
        self._tors[...] = 0.0   # relative spin pad vs face about the normal, its anchor
        self._res[...] = 0.0
        self._v_arm = None
        self.t = 0.0
        self.steps = 0
        self.time_physics = 0.0
        self.time_skin = 0.0
        self._read_state()
        return self._result(self._table_contact())

    # ---------------------------------------------------------------- stages
    def _read_state(self) -> None:
        """Stages "Bullet state" and "contact geometry": read the state, derive the inputs.

        Three queries (object pose, object velocity, the pads' and hand's link states
        in one call) into ``self._st``; the digits' joint states are derived from the
        link states and the rotation matrix is computed in the kernel
        (:func:`kernels.contact_geometry`), which writes the skin's input for the next
        step, the contact frames, the joint states and the result's pose values.
        """
        pb, cid = self._pb, self.cid
        pos, orn = pb.getBasePositionAndOrientation(self.obj, physicsClientId=cid)
        vel, omega = pb.getBaseVelocity(self.obj, physicsClientId=cid)
        (pt, _, _, _, _, _, vt, _), (pf, _, _, _, _, _, vf, _), (ph, _, _, _, _, _, vh, _) = \
            pb.getLinkStates(self.hand, self._result_links, computeLinkVelocity=1,
                             computeForwardKinematics=1, physicsClientId=cid)
        self._st[:] = (*pos, *orn, *vel, *omega, *pt, *vt, *pf, *vf, *ph, *vh)
        kernels.contact_geometry(self._st, self._face, self._com, self._wprm, self.skin.inp,
                                 self._geo, self._q, self._res)

    def _table_contact(self) -> tuple[bool, float]:
        """(touching, normal force) of the object on the table.

        Touching means the table pushes on the object.  Bullet also reports points
        within its contact margin (gaps below about 1 mm), and it rests an object some
        10 µm deep and lets that penetration out only as the object rises, so neither a
        gap nor a depth marks the moment of lift-off; the support force does.
        """
        fn = [p[9] for p in self._pb.getContactPoints(self.obj, self.table,
                                                      physicsClientId=self.cid)]
        return (any(f > 0.0 for f in fn), float(sum(fn)))

    def _apply_forces(self, cmd: GripCommand) -> None:
        """Stages "torsion", "wrench split" and "actuators", then the forces into Bullet.

        :func:`kernels.contact_wrench` turns the skin's totals into the forces on the
        pads and the object and the actuator forces; here they are applied: one force
        per pad in contact, the object's couple, the four digit joint forces in one
        call, the arm's velocity targets only when they change (Bullet keeps them).
        """
        pb, cid = self._pb, self.cid
        c = self._cmd
        c[0], c[1], c[2] = cmd.grip_force_n, cmd.load_force_thumb_n, cmd.load_force_finger_n
        kernels.contact_wrench(self.skin.sums, self._geo, self.skin.inp, self._tors,
                               self._wprm, c, self._q, self._st, self._res, self._fout,
                               self._apply)
        f = self._fout.tolist()
        at, af, ao = self._apply.tolist()
        world = pb.WORLD_FRAME
        if at:
            pb.applyExternalForce(self.hand, self.pad_links[0], f[0:3], f[3:6], world,
                                  physicsClientId=cid)
        if af:
            pb.applyExternalForce(self.hand, self.pad_links[1], f[6:9], f[9:12], world,
                                  physicsClientId=cid)
        if ao:
            pb.applyExternalForce(self.obj, -1, f[12:15], f[15:18], world, physicsClientId=cid)
            pb.applyExternalForce(self.obj, -1, f[18:21], f[21:24], world, physicsClientId=cid)
        pb.setJointMotorControlArray(self.hand, self.digit_joints, pb.TORQUE_CONTROL,
                                     forces=f[24:28], physicsClientId=cid)
        v_arm = tuple(float(v) for v in cmd.arm_velocity_mps)
        if v_arm != self._v_arm:      # Bullet keeps motor targets between steps
            pb.setJointMotorControlArray(self.hand, self.arm_joints, pb.VELOCITY_CONTROL,
                                         targetVelocities=v_arm,
                                         forces=[ARM_MAX_FORCE_N] * 3, physicsClientId=cid)
            self._v_arm = v_arm

    def step(self, cmd: GripCommand, *, validated: bool = False) -> StepResult:
        """Advance one ``dt`` and return the state after the step.

        Stages: the skin (both digits, one kernel) from the contact geometry of the
        current state; torsion, wrench split and actuator forces, applied in Bullet;
        one Bullet step; the new state read and its contact geometry computed (the
        next step's skin input); the readout (:class:`StepResult`).

        ``validated``: the caller has just run ``cmd.validate()`` on this command and
        not changed it since (:meth:`TickSamples.run <dexgrip_ros.sim.ticks.TickSamples.run>`
        checks a tick's command once for its steps); otherwise it is checked here.
        """
        if self.spec is None:
            raise UserError("GripperWorld.step called before reset(spec)")
        if not validated:
            cmd.validate()
        t0 = time.perf_counter()
        self.skin.advance(self._same_mu, True, self.dt)
        t1 = time.perf_counter()
        self._apply_forces(cmd)
        self._pb.stepSimulation(physicsClientId=self.cid)
        self.t += self.dt
        self.steps += 1
        table = self._table_contact()
        self._read_state()
        res = self._result(table)
        t2 = time.perf_counter()
        self.time_skin += t1 - t0
        self.time_physics += t2 - t1
        return res

    def _result(self, table: tuple[bool, float]) -> StepResult:
        """Stage "readout": the step's packed result (three fresh arrays)."""
        sk = self.skin
        return StepResult(self.t, sk.out.copy(), sk.flags.copy(),
                          np.concatenate((self._res, sk.sums), axis=None), table[0], table[1],
                          self._grid)

    def reseed(self, seed: int) -> None:
        """Reseed the sensor noise (takes effect at the next reset or step)."""
        self.seed = int(seed)
        self.skin.reseed(self.seed)

    @property
    def real_time_factor(self) -> float:
        wall = self.time_physics + self.time_skin
        return self.t / wall if wall > 0 else float("nan")

    def close(self) -> None:
        if self.cid is not None and self.cid >= 0:
            try:
                self._pb.disconnect(physicsClientId=self.cid)
            except Exception:  # already disconnected
                pass
            self.cid = -1

    def __enter__(self) -> GripperWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass


def warm_up(skin: SkinConfig, dt: float) -> None:
    """Load the compiled kernels into this process: one step of a scratch world.

    numba loads cached machine code on a kernel's first call (about 20 ms here,
    longer after an install, when it compiles): a node calls this at start so that
    its first control tick does not pay it. The scratch world has its own PyBullet
    client and generator, so the node's world and its noise are untouched.
    """
    world = GripperWorld(skin=skin, dt=dt)
    try:
        world.reset(ObjectSpec())
        world.step(GripCommand(grip_force_n=1.0))
    finally:
        world.close()
