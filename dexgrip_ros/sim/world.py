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
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.constants import DIGITS, GRAVITY_MPS2
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.errors import UserError
from dexgrip_ros.sim.skin import SkinConfig, TaxelFrame, TaxelSkin

Y_OPEN = 0.1          # pad-centre distance from the hand axis with the grip joint at 0
APPROACH_GAP_M = 0.004  # pad-to-face gap after reset
Z_TRAVEL_M = 0.03     # vertical joint travel either way
PAD_LINK_MASS = 0.03
Z_LINK_MASS = 0.02
GRIP_DAMPING = 10.0   # N s/m, actuator damping along the grip axis
LOAD_DAMPING = 10.0   # N s/m, along the vertical
OPEN_SPEED = 0.05     # m/s, opening speed when the grip force command is 0
LIMIT_K = 2.0e4       # N/m soft end stops
TABLE_MU = 0.5        # object-table friction (object 0.5 x table 1.0)
NORMAL_ZETA = 0.5     # cap on the damping ratio of the fingertip normal contact
DT_MIN, DT_MAX = 1e-4, 2e-3   # stable step range of the explicit skin-Bullet coupling
SOLVER_RESIDUAL = 1e-12  # Bullet solver residual at which it may stop iterating


@dataclass
class Wrench:
    """Force (N) and torque (N m) the object exerts on a digit.

    World frame; the torque is about the pad's sphere centre.
    """

    force: np.ndarray
    torque: np.ndarray


@dataclass
class StepResult:
    t: float
    taxels: dict[str, TaxelFrame]
    wrench: dict[str, Wrench]
    object_position: np.ndarray      # geometric centre, world (m)
    object_orientation: np.ndarray   # quaternion xyzw
    object_table_contact: bool
    table_normal_n: float            # Bullet's object-table contact normal force
    contact_normal_n: dict[str, float]       # total normal force per digit (skin = Bullet)
    contact_tangential_n: dict[str, np.ndarray]  # (x, y) in the taxel frame
    slip_fraction: dict[str, float]  # slipping share of contact taxels
    pad_position: dict[str, np.ndarray] = field(default_factory=dict)
    hand_position: np.ndarray = field(default_factory=lambda: np.zeros(3))


_ZERO6 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def _rot(m9, v):
    """Row-major 3x3 matrix (tuple of 9) times a 3-vector, in plain floats."""
    return (m9[0] * v[0] + m9[1] * v[1] + m9[2] * v[2],
            m9[3] * v[0] + m9[4] * v[1] + m9[5] * v[2],
            m9[6] * v[0] + m9[7] * v[1] + m9[8] * v[2])


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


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
        self.t = 0.0
        self.time_physics = 0.0
        self.time_skin = 0.0
        self.steps = 0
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
        table_col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.3, 0.3, 0.02],
                                            physicsClientId=cid)
        table_vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[0.3, 0.3, 0.02],
                                         rgbaColor=[0.6, 0.5, 0.4, 1], physicsClientId=cid) \
            if self.gui else -1
        self.table = pb.createMultiBody(0.0, table_col, table_vis, [0, 0, -0.02],
                                        physicsClientId=cid)
        pb.changeDynamics(self.table, -1, lateralFriction=1.0, restitution=0.0,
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
            linkMasses=[1.0, 1.0, 1.0, Z_LINK_MASS, PAD_LINK_MASS, Z_LINK_MASS, PAD_LINK_MASS],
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

    def _build_object(self, spec: ObjectSpec) -> None:
        pb, cid = self._pb, self.cid
        if self.obj >= 0:
            pb.removeBody(self.obj, physicsClientId=cid)
        sx, sy, sz = spec.size_m
        com = np.asarray(spec.com_offset_m, float)
        key = (tuple(spec.size_m), spec.surface_angle_deg, tuple(spec.com_offset_m))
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
            verts = []
            for z in (-sz / 2, sz / 2):
                w = sy / 2 - z * ta
                for x in (-sx / 2, sx / 2):
                    for y in (-w, w):
                        verts.append([x - com[0], y - com[1], z - com[2]])
            col = pb.createCollisionShape(pb.GEOM_MESH, vertices=verts, physicsClientId=cid)
            vis = -1
        self._shapes[key] = (col, vis)
        self.obj = pb.createMultiBody(spec.mass, col, vis, (com + [0, 0, sz / 2]).tolist(),
                                      physicsClientId=cid)
        m = spec.mass
        inertia = [m / 12 * (sy ** 2 + sz ** 2) + m * (com[1] ** 2 + com[2] ** 2),
                   m / 12 * (sx ** 2 + sz ** 2) + m * (com[0] ** 2 + com[2] ** 2),
                   m / 12 * (sx ** 2 + sy ** 2) + m * (com[0] ** 2 + com[1] ** 2)]
        pb.changeDynamics(self.obj, -1, lateralFriction=TABLE_MU, restitution=0.0,
                          spinningFriction=0.0, rollingFriction=0.0,
                          linearDamping=0.0, angularDamping=0.0,
                          localInertiaDiagonal=inertia, physicsClientId=cid)
        g = _face_geometry(spec)
        self._face_point = g["point"] - com       # relative to the COM (base frame)
        self._face_normal, self._face_t1, self._face_t2 = g["normal"], g["t1"], g["t2"]
        self._face_half = g["half"].tolist()
        self._face_point_l = self._face_point.tolist()
        self._face_normal_l = self._face_normal.tolist()
        self._face_t1_l = self._face_t1.tolist()
        self._face_t2_l = self._face_t2.tolist()
        self._com = com
        self._com_l = com.tolist()
        mats = spec.face_materials
        self._mu_s = np.array([mats[d].mu_static for d in DIGITS])
        self._mu_d = np.array([mats[d].mu_dynamic for d in DIGITS])
        self._same_mu = bool(np.array_equal(self._mu_s, self._mu_d))
        self._m_eff = PAD_LINK_MASS * spec.mass / (PAD_LINK_MASS + spec.mass)
        cfg = self.skin_cfg
        self._c_hertz = 4.0 / 3.0 * cfg.E_star * math.sqrt(cfg.radius_m)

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
        self._grip_qmax = Y_OPEN - R / 2
        for j, q in zip(self.arm_joints, (0.0, 0.0, sz / 2), strict=True):
            pb.resetJointState(self.hand, j, q, 0.0, physicsClientId=cid)
        for j in self.digit_joints:
            q = self._grip_q0 if j in (4, 6) else 0.0
            pb.resetJointState(self.hand, j, q, 0.0, physicsClientId=cid)
        self.skin.reset()
        self._theta = [0.0, 0.0]       # relative spin pad vs face about the normal
        self._theta_anchor = [0.0, 0.0]
        self._torsion_sliding = [False, False]
        self._wrench = None
        self._v_arm = None
        self.t = 0.0
        self.steps = 0
        self.time_physics = 0.0
        self.time_skin = 0.0
        self._state = self._read_state()
        return self._result(table=self._table_contact())

    def _read_state(self):
        """Bullet state used by a step and its result (cached between steps).

        Joint positions and speeds of the digits are derived from the pad and hand
        link states (one query fewer per step).
        """
        pb, cid = self._pb, self.cid
        pos, orn = pb.getBasePositionAndOrientation(self.obj, physicsClientId=cid)
        vel, omega = pb.getBaseVelocity(self.obj, physicsClientId=cid)
        links = pb.getLinkStates(self.hand, self._result_links, computeLinkVelocity=1,
                                 computeForwardKinematics=1, physicsClientId=cid)
        (pt, vt), (pf, vf), (ph, vh) = ((lk[0], lk[6]) for lk in links)
        q = (pt[2] - ph[2], pt[1] - ph[1] + Y_OPEN, pf[2] - ph[2], ph[1] + Y_OPEN - pf[1])
        qd = (vt[2] - vh[2], vt[1] - vh[1], vf[2] - vh[2], vh[1] - vf[1])
        m9 = pb.getMatrixFromQuaternion(orn)
        return pos, orn, vel, omega, links, (q, qd), m9

    def _table_contact(self) -> tuple[bool, float]:
        """(touching, normal force) of the object on the table.

        Touching means the table pushes on the object.  Bullet also reports points
        within its contact margin (gaps below about 1 mm), and it rests an object some
        10 µm deep and lets that penetration out only as the object rises, so neither a
        gap nor a depth marks the moment of lift-off; the support force does.
        """
        pts = self._pb.getContactPoints(self.obj, self.table, physicsClientId=self.cid)
        touching = any(p[9] > 0.0 for p in pts)
        return (touching, float(sum(p[9] for p in pts)))

    def step(self, cmd: GripCommand) -> StepResult:
        """Advance one ``dt`` and return the state after the step.

        Skin contact forces from the current state, actuator forces from ``cmd``,
        one Bullet step.
        """
        if self.spec is None:
            raise UserError("GripperWorld.step called before reset(spec)")
        cmd.validate()
        pb, cid, dt = self._pb, self.cid, self.dt
        t0 = time.perf_counter()
        pos, orn, vel, omega, links, (q, qd), m9 = self._state
        R = self.skin_cfg.radius_m
        delta, dU, ddelta = [0.0, 0.0], [[0.0, 0.0], [0.0, 0.0]], [0.0, 0.0]
        geo = []
        for k in range(2):
            n = _rot(m9, self._face_normal_l[k])
            e1 = _rot(m9, self._face_t1_l[k])
            e2 = _rot(m9, self._face_t2_l[k])
            fp = _rot(m9, self._face_point_l[k])
            fp = (pos[0] + fp[0], pos[1] + fp[1], pos[2] + fp[2])
            c = links[k][0]
            v = links[k][6]
            rel = (c[0] - fp[0], c[1] - fp[1], c[2] - fp[2])
            dist = rel[0] * n[0] + rel[1] * n[1] + rel[2] * n[2]
            xc = (c[0] - n[0] * dist, c[1] - n[1] * dist, c[2] - n[2] * dist)
            d1 = xc[0] - fp[0], xc[1] - fp[1], xc[2] - fp[2]
            s1 = d1[0] * e1[0] + d1[1] * e1[1] + d1[2] * e1[2]
            s2 = d1[0] * e2[0] + d1[1] * e2[1] + d1[2] * e2[2]
            on_face = abs(s1) <= self._face_half[1] and abs(s2) <= self._face_half[0]
            delta[k] = R - dist if on_face else -1.0
            lv = (xc[0] - pos[0], xc[1] - pos[1], xc[2] - pos[2])
            wx = _cross(omega, lv)
            vr = (v[0] - vel[0] - wx[0], v[1] - vel[1] - wx[1], v[2] - vel[2] - wx[2])
            dU[k][0] = (vr[0] * e1[0] + vr[1] * e1[1] + vr[2] * e1[2]) * dt
            dU[k][1] = (vr[0] * e2[0] + vr[1] * e2[1] + vr[2] * e2[2]) * dt
            ddelta[k] = -(vr[0] * n[0] + vr[1] * n[1] + vr[2] * n[2])
            spin = -(omega[0] * n[0] + omega[1] * n[1] + omega[2] * n[2])
            geo.append((n, e1, e2, c, xc, spin))
        # Normal damping: the skin's Hunt-Crossley factor (1 + alpha d(delta)/dt), capped
        # at a damping ratio of NORMAL_ZETA for the pad-object pair so that the explicit
        # coupling stays stable for light objects and large grip forces.  The cap is a
        # smooth minimum (a 4-norm): a hard min() kinks the damping force's rate where
        # the cap takes over, 1-2 N/s in a fast grip ramp, a 0.2 mN FA-II transient.
        alpha = self.skin_cfg.normal_damping_s_m
        if alpha > 0.0:
            c_e, m_eff = self._c_hertz, self._m_eff
            for k in range(2):
                d = delta[k]
                if d > 0.0:
                    f_h = c_e * d ** 1.5                          # Hertz force
                    c_max = 2.0 * NORMAL_ZETA * math.sqrt(1.5 * f_h / d * m_eff)
                    r = alpha * f_h / c_max
                    ddelta[k] /= math.sqrt(math.sqrt(1.0 + r * r * r * r))
        t1_ = time.perf_counter()
        sk = self.skin
        sk.step(np.array(delta), np.array(dU), self._mu_s,
                None if self._same_mu else self._mu_d, np.array(ddelta), dt)
        t2_ = time.perf_counter()
        fn_a, ft_a, a_a = sk.force_n.tolist(), sk.force_t.tolist(), sk.contact_radius.tolist()
        G = self.skin_cfg.G
        wrench = []   # (force, torque) per digit
        F = [0.0, 0.0, 0.0]    # total force on the object
        Tq = [0.0, 0.0, 0.0]   # total torque on the object about its COM
        for k in range(2):
            n, e1, e2, c, xc, spin = geo[k]
            fn, (fx, fy), a = fn_a[k], ft_a[k], a_a[k]
            # torsional friction (lumped, Hertz: k = 16/3 G a^3, full slip 3 pi/16 mu N a)
            self._theta[k] += spin * dt
            m_pad = 0.0
            if fn > 0.0:
                k_t = 16.0 / 3.0 * G * a ** 3
                m_trial = -k_t * (self._theta[k] - self._theta_anchor[k])
                mu_t = self._mu_d[k] if self._torsion_sliding[k] else self._mu_s[k]
                if abs(m_trial) > 3 * math.pi / 16 * mu_t * fn * a:
                    m_pad = math.copysign(3 * math.pi / 16 * self._mu_d[k] * fn * a, m_trial)
                    self._theta_anchor[k] = self._theta[k] + m_pad / k_t
                    self._torsion_sliding[k] = True
                else:
                    m_pad = m_trial
                    self._torsion_sliding[k] = False
            else:
                self._theta_anchor[k] = self._theta[k]
                self._torsion_sliding[k] = False
                wrench.append(_ZERO6)
                continue
            f_pad = (n[0] * fn + e1[0] * fx + e2[0] * fy, n[1] * fn + e1[1] * fx + e2[1] * fy,
                     n[2] * fn + e1[2] * fx + e2[2] * fy)
            pb.applyExternalForce(self.hand, self.pad_links[k], f_pad, c, pb.WORLD_FRAME,
                                  physicsClientId=cid)
            lv = (xc[0] - pos[0], xc[1] - pos[1], xc[2] - pos[2])
            tq = _cross(lv, f_pad)
            for i in range(3):
                F[i] -= f_pad[i]
                Tq[i] -= tq[i] + n[i] * m_pad
            lev = (xc[0] - c[0], xc[1] - c[1], xc[2] - c[2])
            tq = _cross(lev, f_pad)
            wrench.append((f_pad, (tq[0] + n[0] * m_pad, tq[1] + n[1] * m_pad,
                                   tq[2] + n[2] * m_pad)))
        if F[0] or F[1] or F[2] or Tq[0] or Tq[1] or Tq[2]:
            # the object's total wrench as two forces: F/2 +- f at COM +- ell u, with
            # u perpendicular to the torque, so that 2 ell u x f = Tq
            tn = math.sqrt(Tq[0] ** 2 + Tq[1] ** 2 + Tq[2] ** 2)
            if tn > 1e-12:
                ax = (1.0, 0.0, 0.0) if abs(Tq[0]) < 0.9 * tn else (0.0, 1.0, 0.0)
                u = _cross(Tq, ax)
                un = math.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
                u = (u[0] / un, u[1] / un, u[2] / un)
                ell = 0.01
                f = _cross(Tq, u)
                f = (f[0] / (2 * ell), f[1] / (2 * ell), f[2] / (2 * ell))
            else:
                u, f, ell = (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0
            pb.applyExternalForce(self.obj, -1, (0.5 * F[0] + f[0], 0.5 * F[1] + f[1],
                                                 0.5 * F[2] + f[2]),
                                  (pos[0] + ell * u[0], pos[1] + ell * u[1], pos[2] + ell * u[2]),
                                  pb.WORLD_FRAME, physicsClientId=cid)
            pb.applyExternalForce(self.obj, -1, (0.5 * F[0] - f[0], 0.5 * F[1] - f[1],
                                                 0.5 * F[2] - f[2]),
                                  (pos[0] - ell * u[0], pos[1] - ell * u[1], pos[2] - ell * u[2]),
                                  pb.WORLD_FRAME, physicsClientId=cid)
        w6 = np.array(wrench)                 # (digit, force|torque, xyz), one allocation
        self._wrench = {"thumb": Wrench(w6[0, 0], w6[0, 1]),
                        "finger": Wrench(w6[1, 0], w6[1, 1])}
        # actuators
        gf = float(cmd.grip_force_n)
        forces = []
        for k, lf in enumerate((cmd.load_force_thumb_n, cmd.load_force_finger_n)):
            qz, qy = q[2 * k], q[2 * k + 1]
            vz, vy = qd[2 * k], qd[2 * k + 1]
            fz = float(lf) + (Z_LINK_MASS + PAD_LINK_MASS) * GRAVITY_MPS2 - LOAD_DAMPING * vz
            if qz > Z_TRAVEL_M:
                fz -= LIMIT_K * (qz - Z_TRAVEL_M) + 20.0 * vz
            elif qz < -Z_TRAVEL_M:
                fz -= LIMIT_K * (qz + Z_TRAVEL_M) + 20.0 * vz
            if gf > 0.0:
                fy = gf - GRIP_DAMPING * vy
            else:
                fy = -GRIP_DAMPING * (vy + OPEN_SPEED)
            if qy < 0.0:
                fy -= LIMIT_K * qy + 20.0 * vy
            elif qy > self._grip_qmax:
                fy -= LIMIT_K * (qy - self._grip_qmax) + 20.0 * vy
            forces += [fz, fy]
        pb.setJointMotorControlArray(self.hand, self.digit_joints, pb.TORQUE_CONTROL,
                                     forces=forces, physicsClientId=cid)
        v_arm = tuple(float(v) for v in cmd.arm_velocity_mps)
        if v_arm != self._v_arm:      # Bullet keeps motor targets between steps
            pb.setJointMotorControlArray(self.hand, self.arm_joints, pb.VELOCITY_CONTROL,
                                         targetVelocities=v_arm, forces=[2000.0] * 3,
                                         physicsClientId=cid)
            self._v_arm = v_arm
        pb.stepSimulation(physicsClientId=cid)
        self.t += dt
        self.steps += 1
        table = self._table_contact()
        self._state = self._read_state()
        res = self._result(table=table)
        t3_ = time.perf_counter()
        self.time_skin += t2_ - t1_
        self.time_physics += (t3_ - t0) - (t2_ - t1_)
        return res

    def _result(self, table: tuple[bool, float]) -> StepResult:
        sk = self.skin
        pos, orn, _, _, links, _, m9 = self._state
        cc = _rot(m9, self._com_l)
        # object centre, orientation, pad and hand positions: one allocation
        p = np.array(((pos[0] - cc[0], pos[1] - cc[1], pos[2] - cc[2], 0.0), orn,
                      (*links[0][0], 0.0), (*links[1][0], 0.0), (*links[2][0], 0.0)))
        sf = sk.slip_fraction().tolist()
        fn = sk.force_n.tolist()
        wrench = self._wrench or {d: Wrench(np.zeros(3), np.zeros(3)) for d in DIGITS}
        return StepResult(
            t=self.t, taxels={"thumb": sk.frame(0), "finger": sk.frame(1)}, wrench=wrench,
            object_position=p[0, :3], object_orientation=p[1],
            object_table_contact=table[0], table_normal_n=table[1],
            contact_normal_n={"thumb": fn[0], "finger": fn[1]},
            contact_tangential_n={"thumb": sk.force_t[0], "finger": sk.force_t[1]},
            slip_fraction={"thumb": sf[0], "finger": sf[1]},
            pad_position={"thumb": p[2, :3], "finger": p[3, :3]},
            hand_position=p[4, :3])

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
