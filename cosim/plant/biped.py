"""The PyBullet biped: the plant of the co-simulation, with two verbs, ``reset`` and ``step``.

The plant owns all physical state (PyBullet's bodies, the bristle states of the paper's
friction model) and nothing else: it knows no FMU, no pattern and no recording.  Each ``step``
applies joint commands — position targets (the ideal-tracking mode) or torques (from the
actuators) — advances one fixed physics step, and returns what the master and its observers
may read: joint angles and rates, segment CoMs, contact forces per foot and the centre of
pressure, and whether the robot has fallen.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import native
from ..actuation.load import JOINT_DAMPING
from ..model.body import JOINTS, LEGS, SEGMENT_NAMES, BodyModel
from ..model.kinematics import heel_local, toe_local
from . import contact as paper_contact
from .coupling import ImplicitStep, LinearTorque
from .urdf import BASE_JOINTS, biped_urdf

try:
    from . import _states
except ImportError:  # not compiled: observe reads the joint states in Python
    _states = None

CONTACT_MODELS = ("pybullet", "paper")


def _pybullet():
    """PyBullet, imported with its build banner silenced: its C code prints the banner on stderr
    (file descriptor 2, buffered by C's stdio) when the module loads, where Python's own
    redirection cannot reach, so fd 2 points to /dev/null around the import and the C buffers
    are flushed there."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    import ctypes

    sys.stderr.flush()
    saved, null = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 2)
    try:
        import pybullet

        ctypes.CDLL(None).fflush(None)
    finally:
        os.dup2(saved, 2)
        os.close(null)
        os.close(saved)
    return pybullet


@dataclass(frozen=True)
class PlantSettings:
    time_step: float = 1e-3          # s
    contact: str = "pybullet"        # or "paper" (Eq 7-11)
    friction: float = 0.8            # PyBullet's lateral friction coefficient
    position_gain: float = 0.3       # ideal tracking: PyBullet's position-control gains
    velocity_gain: float = 1.0
    max_joint_torque: float = 50.0   # N.m, the ideal tracker's force limit (effectively unlimited)
    fall_pitch: float = 1.0          # rad: trunk pitch beyond this is a fall
    fall_hip_fraction: float = 0.5   # hip below this fraction of the standing hip height is a fall
    solver_iterations: int = 100
    paper_contact: paper_contact.ContactParameters = field(default_factory=paper_contact.ContactParameters)


class ContactReading(NamedTuple):
    """The floor's push on the feet at one instant."""

    forces: np.ndarray  # (2, 2): legs r, l; x and up (N)
    cop: float          # x of the centre of pressure (m); NaN without contact
    extent: np.ndarray  # (2, 2): legs r, l; first and last x of the foot's loaded points (m), NaN if none


class PlantState(NamedTuple):
    """What the plant shows after every step, cheaply (segment CoMs and contact forces are
    read on demand by observers: :meth:`BipedPlant.segment_coms`, :meth:`BipedPlant.contact`).
    A NamedTuple: immutable, and built in two thirds of a dataclass's time (0.4 against 0.6 us),
    as one is made at every physics step."""

    time: float
    q: np.ndarray               # joint angles in JOINTS order, our conventions (rad)
    qd: np.ndarray              # joint rates (rad/s)
    applied_torque: np.ndarray  # torque the joints received over the last step (N.m)
    base: np.ndarray            # hip x, hip y (up), trunk pitch
    fallen: bool = False
    fall_reason: str = ""       # why, when fallen


# PyBullet DIRECT worlds a closed plant left, for the next plant of this process: connecting one
# costs about 12 ms, as much as 400 physics steps, and a filter's worker builds a plant for every
# candidate's ideal tracking and walk.  A returned world is reset (resetSimulation), and every
# plant sets all it uses when it builds (gravity, step, solver iterations), so nothing carries
# over (tested: a walk in a reused world is the walk in a fresh one, bit for bit).  Kept per
# process: a forked child starts with none of its parent's.
_IDLE_WORLDS: tuple[int, list[int]] = (os.getpid(), [])
_MAX_IDLE_WORLDS = 2


def _idle_worlds() -> list[int]:
    """This process's idle worlds (none inherited from a parent)."""
    global _IDLE_WORLDS
    if _IDLE_WORLDS[0] != os.getpid():
        _IDLE_WORLDS = (os.getpid(), [])
    return _IDLE_WORLDS[1]


def _connect(pb) -> int:
    try:
        return _idle_worlds().pop()  # (pop is atomic: threads of one process cannot share a world)
    except IndexError:
        return pb.connect(pb.DIRECT)


def _release(pb, client: int) -> None:
    idle = _idle_worlds()
    if len(idle) < _MAX_IDLE_WORLDS and pb.isConnected(client):
        pb.resetSimulation(physicsClientId=client)
        idle.append(client)
    else:
        pb.disconnect(physicsClientId=client)


class BipedPlant:
    """A planar biped of ``body`` in a PyBullet DIRECT (headless) world."""

    def __init__(self, body: BodyModel, settings: PlantSettings, urdf_path: Path):
        pb = _pybullet()

        if settings.contact not in CONTACT_MODELS:
            raise ValueError(f"contact model must be one of {CONTACT_MODELS}, not {settings.contact!r}")
        self.pb = pb
        self.body = body
        self.settings = settings
        self.urdf_path = Path(urdf_path)
        self.urdf_path.parent.mkdir(parents=True, exist_ok=True)
        self.urdf_path.write_text(biped_urdf(body))
        self.client = _connect(pb)
        self._contact_params = settings.paper_contact.scaled_to(body.mass)
        # observe's reader of PyBullet's joint states: _states.c where compiled and allowed
        self._read_states = _states.joint_states if _states is not None and native.enabled() else None
        self._build()

    # ---------------------------------------------------------------- construction

    def _build(self) -> None:
        pb, c = self.pb, self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setTimeStep(self.settings.time_step, physicsClientId=c)
        pb.setPhysicsEngineParameter(numSolverIterations=self.settings.solver_iterations, physicsClientId=c)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        self.floor = pb.createMultiBody(0, plane, physicsClientId=c)
        pb.changeDynamics(self.floor, -1, lateralFriction=self.settings.friction, physicsClientId=c)
        self.robot = pb.loadURDF(str(self.urdf_path), useFixedBase=True,
                                 flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        names = {pb.getJointInfo(self.robot, j, physicsClientId=c)[1].decode(): j
                 for j in range(pb.getNumJoints(self.robot, physicsClientId=c))}
        self.base_index = [names[n] for n in BASE_JOINTS]
        self.joint_index = [names[n] for n in JOINTS]
        self._actuated = np.array(self.joint_index)
        # link index of a segment = index of the joint that carries it
        self.link_index = {"trunk": names["base_pitch"]}
        for leg in LEGS:
            self.link_index[f"thigh_{leg}"] = names[f"hip_{leg}"]
            self.link_index[f"shank_{leg}"] = names[f"knee_{leg}"]
            self.link_index[f"foot_{leg}"] = names[f"ankle_{leg}"]
        self.segment_links = [self.link_index[n] for n in SEGMENT_NAMES]
        self.foot_links = [self.link_index[f"foot_{leg}"] for leg in LEGS]
        for j in range(pb.getNumJoints(self.robot, physicsClientId=c)):
            # the actuated joints' own damping is the one the fast path's one-joint loads use (Eq 12's
            # c_r for an FMU that damps its joint itself); the base's joints are free.  Set here as
            # well as in the URDF: PyBullet reports the URDF's value either way, but the walks differ
            # without this call's (measured: the results pages' reproductions fail)
            damping = JOINT_DAMPING if j in self.joint_index else 0.0
            pb.changeDynamics(self.robot, j, linearDamping=0, angularDamping=0, jointDamping=damping,
                              lateralFriction=self.settings.friction, physicsClientId=c)
        # no motors unless a mode asks for them: PyBullet starts every joint with a velocity motor
        all_joints = self.base_index + self.joint_index
        pb.setJointMotorControlArray(self.robot, all_joints, pb.VELOCITY_CONTROL, forces=[0.0] * len(all_joints),
                                     physicsClientId=c)
        if self.settings.contact == "paper":
            for link in self.foot_links:  # the paper's forces replace PyBullet's contact
                pb.setCollisionFilterPair(self.robot, self.floor, link, -1, 0, physicsClientId=c)
            n = self._contact_params.segments
            s = np.linspace(0.0, 1.0, n)
            heel, toe = np.array(heel_local(self.body)), np.array(toe_local(self.body))
            self._sole = heel[None, :] + s[:, None] * (toe - heel)[None, :]  # (n, 2) forward, up
            self._bristles = np.zeros((2, n))
        self._torque = np.zeros(len(JOINTS))
        self._torque_mode = False  # the last step applied torques (True) or position targets
        self._fresh = True  # built and not yet reset into a pose
        self._step_point, self._step = None, None  # the implicit coupling's prepared step, per communication point
        self._steps_since = 0  # physics steps taken since that communication point
        dofs = len(self.base_index) + len(self.joint_index)
        self._q_all, self._qd_all = np.zeros(dofs), np.zeros(dofs)
        # observe() reads PyBullet's joint states of the base's 3 and the 6 actuated joints, in
        # that order; _every_dof() puts them at these indices of the all-dofs arrays
        self._observed = self.base_index + self.joint_index
        self._observed_at = np.array(self._observed)
        n = len(JOINTS)  # the position motors' gains, force limits and zero rates, as PyBullet takes them
        self._motor_gains = ([self.settings.position_gain] * n, [self.settings.velocity_gain] * n,
                             [self.settings.max_joint_torque] * n, [0.0] * n)
        self._fall_hip = self.settings.fall_hip_fraction * self.body.standing_hip_height
        self._paper_forces, self._paper_moment, self._paper_normal = np.zeros((2, 2)), 0.0, 0.0
        self._paper_extent = np.full((2, 2), np.nan)
        self.time = 0.0

    # ---------------------------------------------------------------- the two verbs

    def reset(self, q: np.ndarray, qd: np.ndarray, base: np.ndarray, base_rate: np.ndarray) -> PlantState:
        """Put the robot in a pose: joint angles and rates, hip (x, up, trunk pitch) and its rates."""
        pb, c = self.pb, self.client
        if not self._fresh:  # (a world just built is the world a rebuild would give)
            self._build()
        self._fresh = False
        for j, value, rate in zip(self.base_index, base, base_rate):
            pb.resetJointState(self.robot, j, float(value), float(rate), physicsClientId=c)
        for j, value, rate in zip(self.joint_index, q, qd):
            pb.resetJointState(self.robot, j, float(value), float(rate), physicsClientId=c)
        self.time = 0.0
        return self.observe()

    def step(self, torque: np.ndarray | None = None, position: np.ndarray | None = None,
             velocity: np.ndarray | None = None, linear: LinearTorque | None = None) -> PlantState:
        """One physics step under joint torques, position and velocity targets (ideal tracking), or
        linearised actuator torques solved implicitly over the step (``coupling.py``)."""
        pb, c = self.pb, self.client
        self._fresh = False
        if linear is not None:
            torque = self._implicit(linear)
        self._torque_mode = position is None
        if position is not None:
            gains = self._motor_gains
            pb.setJointMotorControlArray(
                self.robot, self.joint_index, pb.POSITION_CONTROL, targetPositions=position.tolist(),
                targetVelocities=gains[3] if velocity is None else velocity.tolist(),
                positionGains=gains[0], velocityGains=gains[1], forces=gains[2], physicsClientId=c)
        else:
            self._torque[:] = torque
            pb.setJointMotorControlArray(self.robot, self.joint_index, pb.TORQUE_CONTROL,
                                         forces=self._torque.tolist(), physicsClientId=c)
        if self.settings.contact == "paper":
            self._apply_paper_contact()
        pb.stepSimulation(physicsClientId=c)
        self.time += self.settings.time_step
        return self.observe()

    def _implicit(self, linear: LinearTorque) -> np.ndarray:
        pb, c = self.pb, self.client
        actuated = self._actuated
        if linear.point != self._step_point:  # a new communication point: the robot's response there
            q, qd = self._every_dof()
            mass = np.array(pb.calculateMassMatrix(self.robot, q, physicsClientId=c))
            bias = np.array(pb.calculateInverseDynamics(self.robot, q, qd, [0.0] * len(q), physicsClientId=c))
            # the response, held with K and D over the communication step: implicit_torque, prepared
            self._step = ImplicitStep.at_point(mass, self._contact_jacobian(q, qd), bias, actuated, linear,
                                               self.settings.time_step)
            self._step_point, self._steps_since = linear.point, 0
        self._steps_since += 1  # the torque at the end of this step, so many steps after the point
        return self._step.torque(self._q, self._qd,  # the actuated joints, JOINTS order
                                 self._steps_since * self.settings.time_step)

    def _every_dof(self) -> tuple[list, list]:
        """Angle and rate of every degree of freedom by PyBullet's index, as last observed (the
        mass matrix's and the Jacobians' arguments)."""
        self._q_all[self._observed_at], self._qd_all[self._observed_at] = self._position, self._rate
        return self._q_all.tolist(), self._qd_all.tolist()

    def _contact_jacobian(self, q: list, qd: list) -> np.ndarray | None:
        """Rows x and up of the Jacobian of every foot point touching the floor, over all the
        degrees of freedom (None without contact)."""
        pb, c = self.pb, self.client
        if self.settings.contact == "paper":
            points = [(link, world) for i, link in enumerate(self.foot_links)
                      for world in self._foot_points(i)[0] if world[2] <= 0]
        else:
            points = [(p[3], p[5]) for p in pb.getContactPoints(self.robot, self.floor, physicsClientId=c)
                      if p[3] in self.foot_links]
        rows = []
        zeros = [0.0] * len(q)
        feet = {}  # per foot touching: its URDF link frame's origin and Jacobian there
        for link, world in points:
            if link not in feet:
                # one Jacobian per foot, at its link frame's origin (calculateJacobian's
                # localPosition is measured from there, in the inertial frame's axes: bullet3 issue
                # #4668; its docs say "around its centre of mass", from where the points sat 16 mm
                # off, the foot's CoM offset: tested); a point p of the foot moves with
                # v_o + omega x (p - o)
                origin = pb.getLinkState(self.robot, link, computeForwardKinematics=1, physicsClientId=c)[4]
                feet[link] = origin, pb.calculateJacobian(self.robot, link, [0.0, 0.0, 0.0], q, qd, zeros,
                                                          physicsClientId=c)
            origin, ((vx, _, vz), (wx, wy, wz)) = feet[link]
            d0, d1, d2 = world[0] - origin[0], world[1] - origin[1], world[2] - origin[2]
            # rows x and up of v_o + omega x d, in Python floats (numpy per row costs more)
            rows.append([a + d2 * b - d1 * e for a, b, e in zip(vx, wy, wz)])
            rows.append([a + d1 * b - d0 * e for a, b, e in zip(vz, wx, wy)])
        return np.array(rows) if rows else None

    def close(self) -> None:
        if self.client is not None:
            _release(self.pb, self.client)
            self.client = None

    # ---------------------------------------------------------------- contact

    def _foot_points(self, leg_index: int):
        """World positions (n, 2: x, up) and velocities of the sole points of one foot."""
        pb, c = self.pb, self.client
        link = self.foot_links[leg_index]
        state = pb.getLinkState(self.robot, link, computeLinkVelocity=1, computeForwardKinematics=1,
                                physicsClientId=c)
        frame_pos, frame_orn = np.array(state[4]), state[5]
        v_com, omega = np.array(state[6]), np.array(state[7])
        com = np.array(state[0])
        rot = np.array(pb.getMatrixFromQuaternion(frame_orn)).reshape(3, 3)
        local = np.zeros((len(self._sole), 3))
        local[:, 0], local[:, 2] = self._sole[:, 0], self._sole[:, 1]
        world = frame_pos[None, :] + local @ rot.T
        vel = v_com[None, :] + np.cross(omega[None, :], world - com[None, :])
        return world, vel

    def _apply_paper_contact(self) -> None:
        pb, c, p = self.pb, self.client, self._contact_params
        n = p.segments
        self._paper_forces = np.zeros((2, 2))
        self._paper_extent = np.full((2, 2), np.nan)
        self._paper_moment = 0.0
        self._paper_normal = 0.0
        for i, link in enumerate(self.foot_links):
            world, vel = self._foot_points(i)
            depth, depth_rate = -world[:, 2], -vel[:, 2]
            N = paper_contact.normal_force(depth, depth_rate, p.stiffness / n, p.damping / n)
            v = vel[:, 0]
            z, zdot = paper_contact.advance_bristles(self._bristles[i], v, self.settings.time_step, p)
            z = np.where(N > 0, z, 0.0)  # a point off the floor lets its bristle go
            self._bristles[i] = z
            F = np.where(N > 0, paper_contact.friction_force(N, z, zdot, v, p), 0.0)
            for k in np.flatnonzero(N > 0):
                pb.applyExternalForce(self.robot, link, [float(F[k]), 0.0, float(N[k])],
                                      [float(world[k, 0]), float(world[k, 1]), float(world[k, 2])],
                                      pb.WORLD_FRAME, physicsClientId=c)
            self._paper_forces[i] = F.sum(), N.sum()
            loaded = world[N > 0, 0]
            self._paper_extent[i] = (loaded.min(), loaded.max()) if loaded.size else (np.nan, np.nan)
            self._paper_moment += float(np.sum(N * world[:, 0]))
            self._paper_normal += float(N.sum())

    def _contact_forces(self) -> "ContactReading":
        if self.settings.contact == "paper":
            normal = self._paper_normal
            cop = self._paper_moment / normal if normal > 1e-9 else float("nan")
            return ContactReading(self._paper_forces.copy(), cop, self._paper_extent.copy())
        pb, c = self.pb, self.client
        forces = np.zeros((2, 2))
        extent = np.full((2, 2), np.nan)
        moment = normal = 0.0
        for point in pb.getContactPoints(self.robot, self.floor, physicsClientId=c):
            link, position, fn = point[3], point[6], point[9]
            if link not in self.foot_links:
                continue
            leg = self.foot_links.index(link)
            # friction directions are unit vectors in the world frame; keep their x parts
            fx = point[10] * point[11][0] + point[12] * point[13][0]
            forces[leg] += (fx, fn)
            moment += fn * position[0]
            normal += fn
            if fn > 0:
                x = position[0]
                extent[leg] = (np.fmin(extent[leg, 0], x), np.fmax(extent[leg, 1], x))
        cop = moment / normal if normal > 1e-9 else float("nan")
        return ContactReading(forces, cop, extent)

    # ---------------------------------------------------------------- observation

    def observe(self) -> PlantState:
        pb, c = self.pb, self.client
        js = pb.getJointStates(self.robot, self._observed, physicsClientId=c)
        # the base's 3 and the 6 actuated joints' positions | rates | applied torques, in one
        # fresh array (the state's arrays are views of it, so no later step changes them)
        n = len(js)
        values = np.empty(3 * n)
        if self._read_states is not None:  # _states.c: the same floats, from C
            finite = self._read_states(js, values)
        else:
            values[:n], values[n:2 * n], values[2 * n:] = ([s[0] for s in js], [s[1] for s in js],
                                                           [s[3] for s in js])
            finite = bool(np.isfinite(values[:2 * n]).all())
        self._position, self._rate = values[:n], values[n:2 * n]  # every degree of freedom, for the implicit step
        base, q, qd = values[:3], values[3:n], values[n + 3:2 * n]
        self._q, self._qd = q, qd
        applied = self._torque.copy() if self._torque_mode else values[2 * n + 3:]
        reason = ""
        pitch, hip = float(values[2]), float(values[1])
        if not finite:
            reason = "the state is not finite"
        elif abs(pitch) > self.settings.fall_pitch:
            reason = f"trunk pitch {math.degrees(pitch):.0f} deg"
        elif hip < self._fall_hip:
            reason = f"hip height {hip * 1000:.0f} mm"
        return PlantState(self.time, q, qd, applied, base, bool(reason), reason)

    def segment_coms(self) -> np.ndarray:
        """(7, 2) segment CoMs in SEGMENT_NAMES order: x and up (m)."""
        links = self.pb.getLinkStates(self.robot, self.segment_links, physicsClientId=self.client)
        return np.array([[s[0][0], s[0][2]] for s in links])

    def contact(self) -> "ContactReading":
        """Ground force on each foot, the centre of pressure and where each foot is loaded."""
        return self._contact_forces()

    def render(self, width: int = 480, height: int = 320, target_x: float = 0.0) -> np.ndarray:
        """An RGB image of the robot from the side (PyBullet's TinyRenderer, no display needed)."""
        pb, c = self.pb, self.client
        h = self.body.height
        view = pb.computeViewMatrix(cameraEyePosition=[target_x, -2.2 * h, 0.45 * h],
                                    cameraTargetPosition=[target_x, 0, 0.4 * h], cameraUpVector=[0, 0, 1],
                                    physicsClientId=c)
        projection = pb.computeProjectionMatrixFOV(fov=40, aspect=width / height, nearVal=0.01, farVal=10 * h,
                                                   physicsClientId=c)
        _, _, rgb, _, _ = pb.getCameraImage(width, height, view, projection, renderer=pb.ER_TINY_RENDERER,
                                            physicsClientId=c)
        return np.reshape(np.asarray(rgb, dtype=np.uint8), (height, width, 4))[:, :, :3]
