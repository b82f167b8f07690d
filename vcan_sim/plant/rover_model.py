"""The Rocky 7 rover in pybullet: a six-wheel rocker-bogie with two steered front wheels.

``RoverModel`` is the physical half of the plant. It owns one pybullet DIRECT client
(its own physics client id, so models never share a world) holding the scenario's
terrain and rocks (``vcan_sim.plant.terrain``) and the rover, built from a URDF generated from
``vcan_sim.plant.params``. The electronics (``vcan_sim.plant.ecus``) drive it through this API only:

- actuators: ``set_wheel_velocity`` (a velocity loop with a torque limit: pybullet
  VELOCITY_CONTROL whose force is the torque limit) and ``set_steer_position`` (a position
  loop with torque and rate limits); commands hold until changed;
- time: ``step(dt_s)`` advances physics by exactly ``dt_s`` in fixed substeps;
- sensors (truth, the electronics add noise and quantisation): ``wheel_state``,
  ``steer_state``, ``body_rates_rad_s``, ``gravity_in_body``, ``roll_pitch_rad``;
- ground truth for tests and telemetry: ``truth_pose``, ``rocker_angles_rad``,
  ``contact_with_rocks``, ``sim_time_s``; stereo: ``render_stereo``.

Frames: body frame x forward, y left, z up, origin on the ground under the centre of the
wheel footprint when at rest on flat ground (``pilot.geometry``); world frame z up.
Wheel order LF LM LR RF RM RR; steering order LF RF. Signs: a positive wheel velocity
rolls the rover forward; a positive steering angle turns the wheel to the left (CCW about
z); a positive rocker angle turns the rocker's front end down (about +y). Pitch is
positive nose down, roll positive right side down (``pilot.types.ImuSample``).

The left and right rockers are coupled by a differential (a pybullet gear constraint:
left angle = − right angle), so the body's pitch is the mean of the two rockers'. The
rocker and bogie pivots are passive (their default velocity motors are switched off).
Wheels collide as spheres of the wheel radius. At the start of every ``step`` call each
wheel's friction follows the ground under it (patches) and its side (and, in loose soil,
traction) friction is scaled by its slip, as ``docs/parameters.md`` explains.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from types import TracebackType

import pybullet as pb

from pilot.stereo_frame import StereoFrame
from vcan_sim.plant.cameras import EyeView, StereoRig, StereoTruth
from vcan_sim.plant.params import DEFAULT_PARAMS, RoverParams
from vcan_sim.plant.terrain import GroundContact, Terrain
from vcan_sim.scenarios.model import Scenario

WHEEL_JOINTS: tuple[str, ...] = (
    "wheel_LF",
    "wheel_LM",
    "wheel_LR",
    "wheel_RF",
    "wheel_RM",
    "wheel_RR",
)
STEER_JOINTS: tuple[str, ...] = ("steer_LF", "steer_RF")
ROCKER_JOINTS: tuple[str, ...] = ("rocker_L", "rocker_R")
BOGIE_JOINTS: tuple[str, ...] = ("bogie_L", "bogie_R")

_SETTLE_S = 0.6  # braked settling on the ground before sim time 0
_GEAR_MAX_FORCE_N = 10_000.0  # the differential is rigid: far above any rocker load
# pybullet position-motor gains of the steering: stiff, converging within a few steps
# without overshoot at 100 Hz (the drive's rate limit is pybullet's maxVelocity).
_STEER_POSITION_GAIN = 0.3
_STEER_VELOCITY_GAIN = 1.0

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class StereoViews:
    """``RoverModel.stereo_views``: the cameras' views and the world (x, y) they look at."""

    left: EyeView
    right: EyeView
    view_centre: tuple[float, float]


@dataclass(frozen=True, slots=True)
class TruthPose:
    """Ground-truth pose of the body frame in the world frame (m, rad)."""

    x_m: float
    y_m: float
    z_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float


class RoverModel:
    """The simulated Rocky 7 in its scenario (see the module docstring).

    Create with :meth:`create`; close with :meth:`close` or use as a context manager.
    """

    def __init__(
        self,
        *,
        client: int,
        body: int,
        scenario: Scenario,
        params: RoverParams,
        terrain: Terrain,
        joints: dict[str, int],
        rig: StereoRig,
    ) -> None:
        self._client = client
        self._body = body
        self.scenario = scenario
        self.params = params
        self.terrain = terrain
        self._joints = joints
        self._wheels = tuple(joints[n] for n in WHEEL_JOINTS)
        self._steers = tuple(joints[n] for n in STEER_JOINTS)
        self._rockers = tuple(joints[n] for n in ROCKER_JOINTS)
        self._rig = rig
        self._sim_time_s = 0.0
        self._mean_rates_rad_s: Vec3 | None = None
        self._ground: list[GroundContact | None] = [None] * len(self._wheels)
        self._anisotropy: list[tuple[float, float]] = [(-1.0, -1.0)] * len(self._wheels)
        self._closed = False
        inertial = pb.getDynamicsInfo(body, -1, physicsClientId=client)
        pos, orn = inertial[3], inertial[4]
        self._com_in_link: tuple[Vec3, Quat] = (
            (float(pos[0]), float(pos[1]), float(pos[2])),
            (float(orn[0]), float(orn[1]), float(orn[2]), float(orn[3])),
        )

    # ------------------------------------------------------------------ lifecycle

    @classmethod
    def create(cls, scenario: Scenario, params: RoverParams = DEFAULT_PARAMS) -> RoverModel:
        """Build the world of ``scenario`` and put the rover at rest at its start pose."""
        client = pb.connect(pb.DIRECT)
        if client < 0:
            raise RuntimeError("pybullet could not open a DIRECT client")
        try:
            return cls._build(client, scenario, params)
        except BaseException:
            pb.disconnect(physicsClientId=client)
            raise

    @classmethod
    def _build(cls, client: int, scenario: Scenario, params: RoverParams) -> RoverModel:
        phys = params.physics
        pb.setGravity(0.0, 0.0, -phys.gravity_m_s2, physicsClientId=client)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=phys.step_s,
            numSolverIterations=phys.solver_iterations,
            numSubSteps=0,
            deterministicOverlappingPairs=1,
            # Pyramid friction: the side-slip model scales the lateral friction direction,
            # which in a friction cone would eat the longitudinal (traction) budget.
            enableConeFriction=0,
            physicsClientId=client,
        )
        terrain = Terrain.build(
            client, scenario, contact=params.contact, render=params.terrain_render
        )
        body = _load_urdf(client, rover_urdf(params))
        joints = {
            pb.getJointInfo(body, j, physicsClientId=client)[1].decode(): j
            for j in range(pb.getNumJoints(body, physicsClientId=client))
        }
        model = cls(
            client=client,
            body=body,
            scenario=scenario,
            params=params,
            terrain=terrain,
            joints=joints,
            rig=StereoRig(client, params.camera),
        )
        model._configure_joints()
        model._place_at_start()
        return model

    def close(self) -> None:
        """Disconnect the pybullet client (idempotent)."""
        if not self._closed:
            self._closed = True
            pb.disconnect(physicsClientId=self._client)

    def __enter__(self) -> RoverModel:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def client_id(self) -> int:
        """The pybullet physics client id of this model's world."""
        return self._client

    @property
    def body_id(self) -> int:
        """The pybullet body id of the rover."""
        return self._body

    @property
    def sim_time_s(self) -> float:
        """Simulated time since the rover was put down at rest (s)."""
        return self._sim_time_s

    # ------------------------------------------------------------------ actuators

    def set_wheel_velocity(self, index: int, *, target_rad_s: float, max_torque_nm: float) -> None:
        """Velocity loop of wheel ``index`` towards ``target_rad_s`` with a torque limit.

        ``max_torque_nm`` 0 lets the wheel roll freely (a de-energised drive).
        """
        if max_torque_nm < 0.0:
            raise ValueError(f"max_torque_nm must be >= 0, got {max_torque_nm}")
        pb.setJointMotorControl2(
            self._body,
            self._wheels[index],
            pb.VELOCITY_CONTROL,
            targetVelocity=target_rad_s,
            force=max_torque_nm,
            physicsClientId=self._client,
        )

    def set_steer_position(
        self,
        index: int,
        *,
        target_rad: float,
        max_torque_nm: float,
        max_rate_rad_s: float | None = None,
    ) -> None:
        """Position loop of steering ``index`` (LF, RF) towards ``target_rad``.

        The target is clamped to the steering limit; ``max_rate_rad_s`` (default the
        drive's rate limit from the parameters) caps the slew rate.
        """
        if max_torque_nm < 0.0:
            raise ValueError(f"max_torque_nm must be >= 0, got {max_torque_nm}")
        limit = self.params.geometry.steer_limit_rad
        rate = self.params.steer_drive.max_rate_rad_s if max_rate_rad_s is None else max_rate_rad_s
        pb.setJointMotorControl2(
            self._body,
            self._steers[index],
            pb.POSITION_CONTROL,
            targetPosition=min(max(target_rad, -limit), limit),
            force=max_torque_nm,
            maxVelocity=rate,
            positionGain=_STEER_POSITION_GAIN,
            velocityGain=_STEER_VELOCITY_GAIN,
            physicsClientId=self._client,
        )

    # ------------------------------------------------------------------ time

    def step(self, dt_s: float) -> None:
        """Advance physics by exactly ``dt_s``.

        Whole multiples of the physics step run at that step; any other ``dt_s`` is cut
        into the fewest equal substeps no longer than it.
        """
        if dt_s <= 0.0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        self._update_wheel_contacts()
        _, before = self._base_link_pose()
        base = self.params.physics.step_s
        n = max(1, round(dt_s / base))
        if abs(n * base - dt_s) > 1e-9 * max(1.0, dt_s):
            n = math.ceil(dt_s / base - 1e-9)
            sub = dt_s / n
            pb.setPhysicsEngineParameter(fixedTimeStep=sub, physicsClientId=self._client)
            for _ in range(n):
                pb.stepSimulation(physicsClientId=self._client)
            pb.setPhysicsEngineParameter(fixedTimeStep=base, physicsClientId=self._client)
        else:
            for _ in range(n):
                pb.stepSimulation(physicsClientId=self._client)
        self._sim_time_s += dt_s
        _, after = self._base_link_pose()
        self._mean_rates_rad_s = _mean_body_rates(before, after, dt_s)

    # ------------------------------------------------------------------ sensors

    def wheel_state(self, index: int) -> tuple[float, float, float]:
        """(angle rad, velocity rad/s, applied motor torque N·m) of wheel ``index``."""
        pos, vel, _, torque = pb.getJointState(
            self._body, self._wheels[index], physicsClientId=self._client
        )
        return float(pos), float(vel), float(torque)

    def steer_state(self, index: int) -> tuple[float, float]:
        """(angle rad, rate rad/s) of steering ``index`` (LF, RF); positive left."""
        pos, vel, _, _ = pb.getJointState(
            self._body, self._steers[index], physicsClientId=self._client
        )
        return float(pos), float(vel)

    def body_rates_rad_s(self) -> Vec3:
        """Angular velocity of the body in the body frame (x, y, z), rad/s: the mean over
        the last ``step`` (its rotation over its duration), as a rate gyro sampled at the
        cycle rate reports it (its anti-alias filter or delta-angle output integrates the
        rate between samples; the instantaneous rate jitters on every rock contact).
        Before the first step, the instantaneous rate."""
        if self._mean_rates_rad_s is not None:
            return self._mean_rates_rad_s
        _, orientation = self._base_link_pose()
        _, angular = pb.getBaseVelocity(self._body, physicsClientId=self._client)
        return _rotate_to_body(orientation, angular)

    def gravity_in_body(self) -> Vec3:
        """Gravity vector in the body frame (m/s²): (0, 0, −g) when level.

        An accelerometer at rest measures minus this (the specific force).
        """
        _, orientation = self._base_link_pose()
        g = self.params.physics.gravity_m_s2
        return _rotate_to_body(orientation, (0.0, 0.0, -g))

    def roll_pitch_rad(self) -> tuple[float, float]:
        """True (roll, pitch) of the body: roll positive right side down, pitch nose down."""
        pose = self.truth_pose()
        return pose.roll_rad, pose.pitch_rad

    def truth_pose(self) -> TruthPose:
        """Pose of the body frame in the world frame."""
        position, orientation = self._base_link_pose()
        roll, pitch, yaw = pb.getEulerFromQuaternion(orientation)
        return TruthPose(
            x_m=float(position[0]),
            y_m=float(position[1]),
            z_m=float(position[2]),
            roll_rad=float(roll),
            pitch_rad=float(pitch),
            yaw_rad=float(yaw),
        )

    def body_velocity_m_s(self) -> Vec3:
        """Linear velocity of the body's centre of mass in the world frame (m/s)."""
        linear, _ = pb.getBaseVelocity(self._body, physicsClientId=self._client)
        return float(linear[0]), float(linear[1]), float(linear[2])

    def rocker_angles_rad(self) -> tuple[float, float]:
        """(left, right) rocker joint angles relative to the body; positive front down."""
        left, right = (
            pb.getJointState(self._body, j, physicsClientId=self._client)[0] for j in self._rockers
        )
        return float(left), float(right)

    def rocker_world_pitches_rad(self) -> tuple[float, float]:
        """(left, right) pitch of the rocker links in the world frame (nose down +)."""
        states = pb.getLinkStates(self._body, list(self._rockers), physicsClientId=self._client)
        pitches = [pb.getEulerFromQuaternion(s[5])[1] for s in states]
        return float(pitches[0]), float(pitches[1])

    def wheel_world_positions(self) -> list[Vec3]:
        """World positions of the six wheel centres, wheel order."""
        states = pb.getLinkStates(self._body, list(self._wheels), physicsClientId=self._client)
        return [(float(s[4][0]), float(s[4][1]), float(s[4][2])) for s in states]

    def contact_with_rocks(self) -> tuple[int, ...]:
        """Indices (into ``scenario.rocks``) of the rocks touching the rover, sorted.

        Contacts are those of the last physics substep; count rising edges for collisions.
        """
        touching: set[int] = set()
        for contact in pb.getContactPoints(bodyA=self._body, physicsClientId=self._client):
            rock = self.terrain.rock_of_body(int(contact[2]))
            if rock is not None:
                touching.add(rock)
        return tuple(sorted(touching))

    # ------------------------------------------------------------------ stereo

    def render_stereo(self, *, cycle: int, stamp_s: float) -> StereoFrame:
        """Render the hazard stereo pair at the current pose (``pilot.stereo_frame``)."""
        return self.render_stereo_truth(cycle=cycle, stamp_s=stamp_s, with_truth=False).frame

    def stereo_views(self) -> StereoViews:
        """What rendering the pair at the current pose needs, for a renderer with a world
        of its own (``vcan_sim.plant.render_workers``): the two views and the point the
        cameras look at (``Terrain.prepare_view``)."""
        position, orientation = self._base_link_pose()
        left, right = self._rig.eye_views(position, orientation)
        return StereoViews(left, right, self._rig.view_centre(position, orientation))

    @property
    def stereo_rig(self) -> StereoRig:
        """The rover's stereo pair (its calibration makes the frames drawn elsewhere)."""
        return self._rig

    def render_stereo_truth(
        self, *, cycle: int, stamp_s: float, with_truth: bool = True
    ) -> StereoTruth:
        """The stereo pair plus, when ``with_truth``, the left camera's true depth and
        which pixels see terrain or rocks (for tests)."""
        position, orientation = self._base_link_pose()
        view_x, view_y = self._rig.view_centre(position, orientation)
        self.terrain.prepare_view(view_x, view_y)
        return self._rig.render(
            position,
            orientation,
            cycle=cycle,
            stamp_s=stamp_s,
            with_truth=with_truth,
            terrain_bodies=self.terrain.tile_bodies,
            rock_bodies=frozenset(self.terrain.rock_bodies),
        )

    # ------------------------------------------------------------------ internals

    def _base_link_pose(self) -> tuple[Vec3, Quat]:
        """Pose of the URDF base link frame (pybullet reports the centre of mass)."""
        com_pos, com_orn = pb.getBasePositionAndOrientation(
            self._body, physicsClientId=self._client
        )
        inv_pos, inv_orn = pb.invertTransform(*self._com_in_link)
        pos, orn = pb.multiplyTransforms(com_pos, com_orn, inv_pos, inv_orn)
        return (float(pos[0]), float(pos[1]), float(pos[2])), (
            float(orn[0]),
            float(orn[1]),
            float(orn[2]),
            float(orn[3]),
        )

    def _configure_joints(self) -> None:
        c = self._client
        for name in (*ROCKER_JOINTS, *BOGIE_JOINTS):
            pb.setJointMotorControl2(
                self._body, self._joints[name], pb.VELOCITY_CONTROL, force=0.0, physicsClientId=c
            )
        for link in range(-1, pb.getNumJoints(self._body, physicsClientId=c)):
            pb.changeDynamics(
                self._body, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=c
            )
        contact = self.params.contact
        for wheel in self._wheels:
            pb.changeDynamics(
                self._body,
                wheel,
                lateralFriction=contact.wheel_lateral_friction,
                rollingFriction=contact.wheel_rolling_friction,
                spinningFriction=contact.wheel_spinning_friction,
                restitution=contact.restitution,
                physicsClientId=c,
            )
        gear = pb.createConstraint(
            self._body,
            self._rockers[0],
            self._body,
            self._rockers[1],
            jointType=pb.JOINT_GEAR,
            jointAxis=[0, 1, 0],
            parentFramePosition=[0, 0, 0],
            childFramePosition=[0, 0, 0],
            physicsClientId=c,
        )
        pb.changeConstraint(
            gear, gearRatio=1.0, maxForce=_GEAR_MAX_FORCE_N, erp=0.2, physicsClientId=c
        )
        brake = self.params.wheel_drive.max_wheel_torque_nm
        for i in range(len(self._wheels)):
            self.set_wheel_velocity(i, target_rad_s=0.0, max_torque_nm=brake)
        for i in range(len(self._steers)):
            self.set_steer_position(
                i, target_rad=0.0, max_torque_nm=self.params.steer_drive.max_torque_nm
            )

    def _place_at_start(self) -> None:
        """Put the rover on the ground at the start pose, aligned with the slope, and let
        it settle with its wheels braked; sim time starts after that."""
        start = self.scenario.start
        z = self.terrain.height_at(start.x_m, start.y_m)
        normal = self.terrain.normal_at(start.x_m, start.y_m)
        orientation = _orientation_on_ground(normal, start.heading_rad)
        link_pos = (start.x_m, start.y_m, z + 0.01)
        com_pos, com_orn = pb.multiplyTransforms(
            link_pos, orientation, self._com_in_link[0], self._com_in_link[1]
        )
        pb.resetBasePositionAndOrientation(
            self._body, com_pos, com_orn, physicsClientId=self._client
        )
        self._update_wheel_contacts()
        for _ in range(round(_SETTLE_S / self.params.physics.step_s)):
            pb.stepSimulation(physicsClientId=self._client)
        self._sim_time_s = 0.0

    def _update_wheel_contacts(self) -> None:
        """Per wheel: the ground's friction under it (patches) and the slip models.

        pybullet has only Coulomb friction, which saturates at any slip. Two scalings
        of a wheel's friction, through pybullet's anisotropic friction in the wheel
        link's frame (y = the axle; x and z spin with the wheel, so they share one
        factor), make its forces grow with slip as a wheel's on soil do:
        - side: clip(slip angle / saturation, min fraction, 1) everywhere;
        - traction, in loose-soil patches only: clip(slip ratio / the patch's
          ``slip_saturation``, min fraction, 1).
        Below ``lateral_slip_min_speed_m_s`` both are 1 (static friction holds).
        """
        contact = self.params.contact
        c = self._client
        radius = self.params.geometry.wheel_radius_m
        states = pb.getLinkStates(
            self._body, list(self._wheels), computeLinkVelocity=1, physicsClientId=c
        )
        spins = pb.getJointStates(self._body, list(self._wheels), physicsClientId=c)
        ground_mu = contact.ground_lateral_friction
        for i, state in enumerate(states):
            if self.scenario.patches or self._ground[i] is None:
                ground = self.terrain.ground_at(state[4][0], state[4][1])
                if ground != self._ground[i]:
                    pb.changeDynamics(
                        self._body,
                        self._wheels[i],
                        lateralFriction=ground.friction / ground_mu,
                        physicsClientId=c,
                    )
                    self._ground[i] = ground
            current = self._ground[i]
            assert current is not None
            m = pb.getMatrixFromQuaternion(state[5])
            axle = (m[1], m[4], m[7])
            v = state[6]
            lateral = v[0] * axle[0] + v[1] * axle[1] + v[2] * axle[2]
            speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            rolling = math.sqrt(max(speed * speed - lateral * lateral, 0.0))
            rim = abs(spins[i][1]) * radius
            side = 1.0
            traction = 1.0
            if speed >= contact.lateral_slip_min_speed_m_s:
                side = _clip_fraction(
                    math.atan2(abs(lateral), rolling) / contact.lateral_slip_saturation_rad,
                    contact.lateral_friction_min_fraction,
                )
            if current.slip_saturation is not None and max(rim, rolling) >= (
                contact.lateral_slip_min_speed_m_s
            ):
                slip_ratio = abs(rim - rolling) / max(rim, rolling)
                traction = _clip_fraction(
                    slip_ratio / current.slip_saturation, contact.lateral_friction_min_fraction
                )
            key = (round(traction, 2), round(side, 2))
            if key != self._anisotropy[i]:
                pb.changeDynamics(
                    self._body,
                    self._wheels[i],
                    anisotropicFriction=[traction, side, traction],
                    physicsClientId=c,
                )
                self._anisotropy[i] = key


def _clip_fraction(value: float, minimum: float) -> float:
    return min(1.0, max(minimum, value))


def _mean_body_rates(before: Quat, after: Quat, dt_s: float) -> Vec3:
    """The constant body-frame angular velocity that turns ``before`` into ``after`` in
    ``dt_s``: the rotation vector of ``conj(before) ⊗ after`` (pybullet's x, y, z, w)."""
    _, relative = pb.multiplyTransforms(
        (0.0, 0.0, 0.0), pb.invertTransform((0, 0, 0), before)[1], (0.0, 0.0, 0.0), after
    )
    x, y, z, w = relative
    if w < 0.0:  # the same rotation, the short way round
        x, y, z, w = -x, -y, -z, -w
    sin_half = math.sqrt(x * x + y * y + z * z)
    if sin_half < 1e-12:
        return (2.0 * x / dt_s, 2.0 * y / dt_s, 2.0 * z / dt_s)
    scale = 2.0 * math.atan2(sin_half, w) / sin_half / dt_s
    return (x * scale, y * scale, z * scale)


def _rotate_to_body(orientation: Quat, vector: Sequence[float]) -> Vec3:
    """World vector expressed in the body frame whose world orientation is given."""
    m = pb.getMatrixFromQuaternion(orientation)  # row-major R (body → world)
    vx, vy, vz = vector
    return (
        m[0] * vx + m[3] * vy + m[6] * vz,
        m[1] * vx + m[4] * vy + m[7] * vz,
        m[2] * vx + m[5] * vy + m[8] * vz,
    )


def _orientation_on_ground(normal: Vec3, heading_rad: float) -> Quat:
    """Quaternion whose z axis is ``normal`` and whose x axis points along ``heading``."""
    nx, ny, nz = normal
    hx, hy = math.cos(heading_rad), math.sin(heading_rad)
    # x axis: heading projected onto the ground plane.
    dot = hx * nx + hy * ny
    xx, xy, xz = hx - dot * nx, hy - dot * ny, -dot * nz
    norm = math.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / norm, xy / norm, xz / norm
    # y = z × x
    yx, yy, yz = ny * xz - nz * xy, nz * xx - nx * xz, nx * xy - ny * xx
    return _quat_from_matrix(((xx, yx, nx), (xy, yy, ny), (xz, yz, nz)))


def _quat_from_matrix(r: tuple[Vec3, Vec3, Vec3]) -> Quat:
    """(x, y, z, w) quaternion of a rotation matrix given by rows."""
    trace = r[0][0] + r[1][1] + r[2][2]
    if trace > 0.0:
        s = 0.5 / math.sqrt(trace + 1.0)
        return (
            (r[2][1] - r[1][2]) * s,
            (r[0][2] - r[2][0]) * s,
            (r[1][0] - r[0][1]) * s,
            0.25 / s,
        )
    if r[0][0] > r[1][1] and r[0][0] > r[2][2]:
        s = 2.0 * math.sqrt(1.0 + r[0][0] - r[1][1] - r[2][2])
        return (0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s, (r[2][1] - r[1][2]) / s)
    if r[1][1] > r[2][2]:
        s = 2.0 * math.sqrt(1.0 + r[1][1] - r[0][0] - r[2][2])
        return ((r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s, (r[0][2] - r[2][0]) / s)
    s = 2.0 * math.sqrt(1.0 + r[2][2] - r[0][0] - r[1][1])
    return ((r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s, (r[1][0] - r[0][1]) / s)


# ---------------------------------------------------------------------- the URDF


def _load_urdf(client: int, urdf: str) -> int:
    fd, path = tempfile.mkstemp(prefix="rocky7-", suffix=".urdf")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(urdf)
        body = pb.loadURDF(
            path,
            basePosition=[0, 0, 1.0],
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
    finally:
        os.unlink(path)
    if body < 0:
        raise RuntimeError("pybullet could not load the generated Rocky 7 URDF")
    return int(body)


def _xyz(v: Sequence[float]) -> str:
    return " ".join(f"{c:.6f}" for c in v)


def _box_inertia(mass: float, size: Sequence[float]) -> str:
    x, y, z = size
    return (
        f'<inertia ixx="{mass * (y * y + z * z) / 12:.6g}" ixy="0" ixz="0" '
        f'iyy="{mass * (x * x + z * z) / 12:.6g}" iyz="0" izz="{mass * (x * x + y * y) / 12:.6g}"/>'
    )


def _inertial(mass: float, origin: Sequence[float], size: Sequence[float]) -> str:
    return (
        f'<inertial><origin xyz="{_xyz(origin)}"/><mass value="{mass:.6g}"/>'
        f"{_box_inertia(mass, size)}</inertial>"
    )


def _box(
    origin: Sequence[float],
    size: Sequence[float],
    rpy: Sequence[float] = (0, 0, 0),
    *,
    colour: str = "0.6 0.6 0.6 1",
    collide: bool = True,
) -> str:
    geometry = f'<geometry><box size="{_xyz(size)}"/></geometry>'
    placed = f'<origin xyz="{_xyz(origin)}" rpy="{_xyz(rpy)}"/>'
    visual = (
        f'<visual>{placed}{geometry}<material name="m"><color rgba="{colour}"/></material></visual>'
    )
    return visual + (f"<collision>{placed}{geometry}</collision>" if collide else "")


def _arm(p0: Sequence[float], p1: Sequence[float], thickness: float) -> str:
    """A box arm from p0 to p1 (link frame), both with the same y."""
    dx, dz = p1[0] - p0[0], p1[2] - p0[2]
    length = math.hypot(dx, dz)
    mid = ((p0[0] + p1[0]) / 2, (p0[1] + p1[1]) / 2, (p0[2] + p1[2]) / 2)
    pitch = math.atan2(-dz, dx)
    return _box(mid, (length, thickness, thickness), (0.0, pitch, 0.0), colour="0.3 0.3 0.35 1")


def rover_urdf(params: RoverParams) -> str:
    """The URDF text of the rover for ``params`` (also handy to inspect the model)."""
    g = params.geometry
    ch = params.chassis
    r = g.wheel_radius_m
    xp, yp, zp = ch.rocker_pivot_x_m, ch.rocker_pivot_y_m, ch.rocker_pivot_z_m
    xb, zb = g.bogie_pivot_x_m, ch.bogie_pivot_z_m
    xf, xm, xr = g.wheel_x_m
    wheel_y = g.track_m / 2.0
    arm = 0.02
    parts: list[str] = ['<?xml version="1.0"?>', '<robot name="rocky7">']
    # Body: box, solar panel; inertial at the rocker pivot's x so each wheel carries 1/6.
    body_inertial_size = ch.body_box_m
    parts.append(
        '<link name="body">'
        + _inertial(ch.body_mass_kg, (xp, 0.0, ch.body_com_z_m), body_inertial_size)
        + _box((0.0, 0.0, ch.body_center_z_m), ch.body_box_m, colour="0.75 0.7 0.6 1")
        + _box((0.0, 0.0, ch.panel_center_z_m), ch.panel_box_m, colour="0.1 0.1 0.3 1")
        + "</link>"
    )
    for side, sign in (("L", 1.0), ("R", -1.0)):
        dy = sign * (wheel_y - yp)  # wheel centre relative to the rocker plane
        # Rocker: pivot on the body side; front arm to above the front wheel, rear arm to
        # the bogie pivot.
        front_top = (xf - xp, 0.0, 2 * r + 0.01 - zp)
        bogie_at = (xb - xp, 0.0, zb - zp)
        parts.append(
            f'<joint name="rocker_{side}" type="revolute"><parent link="body"/>'
            f'<child link="rocker_{side}"/><origin xyz="{_xyz((xp, sign * yp, zp))}"/>'
            f'<axis xyz="0 1 0"/><limit lower="{-ch.rocker_limit_rad}" '
            f'upper="{ch.rocker_limit_rad}" effort="1000" velocity="100"/>'
            f'<dynamics damping="{ch.passive_joint_damping_nm_s}" friction="0"/></joint>'
        )
        parts.append(
            f'<link name="rocker_{side}">'
            + _inertial(ch.rocker_mass_kg, (0.0, 0.0, 0.0), (0.4, arm, 0.1))
            + _arm((0.0, 0.0, 0.0), front_top, arm)
            + _arm((0.0, 0.0, 0.0), bogie_at, arm)
            + _arm(front_top, (xf - xp, 0.0, r - zp + 0.03), arm)
            + "</link>"
        )
        # Steering knuckle at the front wheel centre (vertical axis through it).
        parts.append(
            f'<joint name="steer_{side}F" type="revolute"><parent link="rocker_{side}"/>'
            f'<child link="steer_{side}F"/><origin xyz="{_xyz((xf - xp, dy, r - zp))}"/>'
            f'<axis xyz="0 0 1"/><limit lower="{-g.steer_limit_rad}" '
            f'upper="{g.steer_limit_rad}" effort="1000" velocity="100"/>'
            '<dynamics damping="0" friction="0"/></joint>'
        )
        parts.append(
            f'<link name="steer_{side}F">'
            + _inertial(ch.steer_mass_kg, (0.0, 0.0, 0.0), (0.05, 0.05, 0.05))
            + "</link>"
        )
        parts.append(_wheel_joint(f"{side}F", f"steer_{side}F", (0.0, 0.0, 0.0)))
        parts.append(_wheel_link(f"{side}F", params))
        # Bogie: pivot at x = bogie_pivot_x; middle and rear wheels at its ends.
        parts.append(
            f'<joint name="bogie_{side}" type="revolute"><parent link="rocker_{side}"/>'
            f'<child link="bogie_{side}"/><origin xyz="{_xyz(bogie_at)}"/>'
            f'<axis xyz="0 1 0"/><limit lower="{-ch.bogie_limit_rad}" '
            f'upper="{ch.bogie_limit_rad}" effort="1000" velocity="100"/>'
            f'<dynamics damping="{ch.passive_joint_damping_nm_s}" friction="0"/></joint>'
        )
        middle = (xm - xb, 0.0, r - zb)
        rear = (xr - xb, 0.0, r - zb)
        parts.append(
            f'<link name="bogie_{side}">'
            + _inertial(ch.bogie_mass_kg, (0.0, 0.0, 0.0), (0.2, arm, 0.05))
            + _arm((0.0, 0.0, 0.0), middle, arm)
            + _arm((0.0, 0.0, 0.0), rear, arm)
            + "</link>"
        )
        for name, at in ((f"{side}M", middle), (f"{side}R", rear)):
            parts.append(_wheel_joint(name, f"bogie_{side}", (at[0], dy, at[2])))
            parts.append(_wheel_link(name, params))
    parts.append("</robot>")
    return "\n".join(parts)


def _wheel_joint(name: str, parent: str, origin: Sequence[float]) -> str:
    return (
        f'<joint name="wheel_{name}" type="continuous"><parent link="{parent}"/>'
        f'<child link="wheel_{name}"/><origin xyz="{_xyz(origin)}"/><axis xyz="0 1 0"/>'
        '<dynamics damping="0" friction="0"/></joint>'
    )


def _wheel_link(name: str, params: RoverParams) -> str:
    r = params.geometry.wheel_radius_m
    w = params.geometry.wheel_width_m
    m = params.chassis.wheel_mass_kg
    # The rotor and gearbox, seen through the gear ratio, dominate the spin inertia.
    i_axle = m * r * r / 2.0 + params.wheel_drive.reflected_inertia_kg_m2
    # pybullet wants a physical tensor (triangle inequality): spread the rest evenly.
    i_other = max(m * (3 * r * r + w * w) / 12.0, i_axle / 2.0)
    visual = f'<geometry><cylinder radius="{r:.6f}" length="{w:.6f}"/></geometry>'
    placed = '<origin xyz="0 0 0" rpy="1.5707963 0 0"/>'
    # Collision is a sphere of the wheel radius: pybullet's sphere contact is ~2.5× cheaper
    # than a cylinder's on a heightfield (measured) and rolls at exactly r; it is wider
    # than the tyre (see docs/parameters.md, "wheel collision shape").
    collision = f'<geometry><sphere radius="{r:.6f}"/></geometry>'
    return (
        f'<link name="wheel_{name}"><inertial><origin xyz="0 0 0"/><mass value="{m:.6g}"/>'
        f'<inertia ixx="{i_other:.6g}" ixy="0" ixz="0" iyy="{i_axle:.6g}" iyz="0" '
        f'izz="{i_other:.6g}"/></inertial>'
        f'<visual>{placed}{visual}<material name="tyre"><color rgba="0.15 0.15 0.15 1"/>'
        f'</material></visual><collision><origin xyz="0 0 0"/>{collision}</collision></link>'
    )
