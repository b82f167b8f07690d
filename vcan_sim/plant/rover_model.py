"""The Rocky 7 rover in pybullet: a six-wheel rocker-bogie with two steered front wheels.

More: ``docs/plant.md`` (vcan_sim.plant.rover_model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import TracebackType

import pybullet as pb

from pilot.stereo_frame import StereoFrame
from vcan_sim.plant.cameras import EyeView, StereoCameras, StereoTruth
from vcan_sim.plant.params import DEFAULT_PARAMS, RoverParams
from vcan_sim.plant.rotations import (
    Quat,
    Vec3,
    mean_body_rates,
    orientation_on_ground,
    rotate_to_body,
)
from vcan_sim.plant.terrain import GroundContact, Terrain
from vcan_sim.plant.urdf import load_urdf, rover_urdf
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
        rig: StereoCameras,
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
        body = load_urdf(client, rover_urdf(params))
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
            rig=StereoCameras(client, params.camera),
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
        self._mean_rates_rad_s = mean_body_rates(before, after, dt_s)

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
        return rotate_to_body(orientation, angular)

    def gravity_in_body(self) -> Vec3:
        """Gravity vector in the body frame (m/s²): (0, 0, −g) when level.

        An accelerometer at rest measures minus this (the specific force).
        """
        _, orientation = self._base_link_pose()
        g = self.params.physics.gravity_m_s2
        return rotate_to_body(orientation, (0.0, 0.0, -g))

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
    def stereo_cameras(self) -> StereoCameras:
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
        orientation = orientation_on_ground(normal, start.heading_rad)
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
