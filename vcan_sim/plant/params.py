"""Every physical and electrical parameter of the simulated Rocky 7, with its source.

More: ``docs/plant.md`` (vcan_sim.plant.params).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class GeometryParams:
    """Kinematic geometry; must equal ``pilot.geometry.ROCKY7`` (tested).

    ``wheel_x_m`` are the body-frame x of the front, middle and rear axles at rest on flat
    ground; the front wheel hangs on the rocker, middle and rear on the bogie whose pivot
    is at ``bogie_pivot_x_m``.
    """

    wheel_radius_m: float = 0.065
    """pilot/geometry.py ROCKY7 (13 cm wheels, assumed by the lead: the paper gives none)."""
    wheel_width_m: float = 0.05
    """assumed, because the 40 cm overall width minus the 36 cm track leaves ~5 cm."""
    track_m: float = 0.36
    """pilot/geometry.py ROCKY7; with the wheel width it gives the paper's ~40 cm width."""
    wheel_x_m: tuple[float, float, float] = (0.25, -0.05, -0.25)
    """pilot/geometry.py ROCKY7."""
    bogie_pivot_x_m: float = -0.15
    """pilot/geometry.py ROCKY7 (pivot_x_m): midway between middle and rear axles."""
    steer_limit_rad: float = 1.5
    """pilot/geometry.py ROCKY7."""


@dataclass(frozen=True, slots=True)
class ChassisParams:
    """Body, rockers and bogies (masses, pivots, collision boxes), in the body frame."""

    total_mass_kg: float = 15.7
    """paper section 6."""
    envelope_m: tuple[float, float, float] = (0.60, 0.40, 0.33)
    """paper section 6 (length, width, height). With the lead's axle positions the
    wheels span 0.63 m; the body and solar panel fit within 0.60 m."""
    body_box_m: tuple[float, float, float] = (0.50, 0.24, 0.12)
    """assumed, because it fits inside the envelope between the rockers (y ±0.14)."""
    body_center_z_m: float = 0.21
    """assumed: ~15 cm ground clearance under the body box, like Sojourner-class rovers."""
    panel_box_m: tuple[float, float, float] = (0.56, 0.40, 0.01)
    """assumed: the solar panel is the top of the 33 cm envelope."""
    panel_center_z_m: float = 0.325
    """assumed, so the panel's top is at the paper's 33 cm height."""
    wheel_mass_kg: float = 0.40
    """assumed: wheel, hub motor and gearbox."""
    steer_mass_kg: float = 0.15
    """assumed: the steering actuator and knuckle of a front wheel."""
    rocker_mass_kg: float = 0.70
    """assumed."""
    bogie_mass_kg: float = 0.40
    """assumed."""
    rocker_pivot_x_m: float = -1.0 / 60.0
    """assumed, so the static load is equal on all six wheels: the front wheel (x 0.25)
    and the bogie pivot (x −0.15, two wheels) balance about x = −0.0167."""
    rocker_pivot_y_m: float = 0.14
    """assumed: just inside the wheels (inner face at y 0.155), outside the body box."""
    rocker_pivot_z_m: float = 0.14
    """assumed: 7.5 cm above the axles. The push of the rear wheels on a front wheel held
    by a step acts below this pivot and presses that wheel down; 16 cm made a step of a
    wheel radius unclimbable (measured)."""
    bogie_pivot_z_m: float = 0.12
    """assumed: 5.5 cm above the axles. Under full traction the bogie lifts its middle
    wheel (load moves to the rear one), as real rocker-bogies do."""
    body_com_z_m: float = 0.20
    """assumed: batteries and electronics low in the body box."""
    rocker_limit_rad: float = 0.6
    """assumed: mechanical stops of the rocker (±34°)."""
    bogie_limit_rad: float = 0.8
    """assumed: mechanical stops of the bogie (±46°)."""
    passive_joint_damping_nm_s: float = 0.05
    """assumed: bearing friction of the rocker and bogie pivots, small so they swing."""

    @property
    def body_mass_kg(self) -> float:
        """Mass of the body link: what the wheels, steering, rockers and bogies leave."""
        parts = 6 * self.wheel_mass_kg + 2 * self.steer_mass_kg
        return self.total_mass_kg - parts - 2 * self.rocker_mass_kg - 2 * self.bogie_mass_kg


@dataclass(frozen=True, slots=True)
class ContactParams:
    """Wheel–ground contact. pybullet multiplies the two bodies' friction coefficients."""

    wheel_lateral_friction: float = 0.9
    """assumed: grousered wheels on packed Mars-Yard soil, μ ≈ 0.8–1.0. The wheel–ground
    μ actually used is the scenario's terrain (or patch) ``friction`` (default 0.9),
    set on each wheel every step; this is the value before the first step."""
    ground_lateral_friction: float = 1.0
    """the ground body's own coefficient: 1, so the wheel's coefficient is the μ."""
    rock_lateral_friction: float = 1.0
    """assumed: grousers on a rock edge grip about as well as on soil (combined 0.9).
    Enough for the rocker-bogie to climb a step of a wheel radius (tested) and, pushed
    by its rear wheels, to climb a vertical wall until it tips over backwards (as real
    rocker-bogies do); a scenario gives a wall a low ``friction`` to stop that."""
    wheel_rolling_friction: float = 0.0
    """assumed: rolling resistance is in the drive's torque, not in the contact."""
    lateral_slip_saturation_rad: float = math.radians(25.0)
    """assumed: a wheel's side force grows with its slip angle and saturates at μN past
    25° (rigid wheels in loose-to-packed sand saturate at 10–30°). pybullet has only
    Coulomb friction, which saturates at any slip and made the skid-steered middle and
    rear wheels understeer turns by 13–36 % (measured); the model scales each wheel's
    lateral friction by clip(slip angle / this, ``lateral_friction_min_fraction``, 1)
    every step (turn radius within 2–5 % of the kinematics, measured)."""
    lateral_friction_min_fraction: float = 0.05
    """assumed: side friction left at zero slip angle (a tyre's side force is ~0 there)."""
    lateral_slip_min_speed_m_s: float = 0.005
    """assumed: below this wheel speed the slip angle is undefined and the full (static)
    friction holds the rover, e.g. parked on a side slope."""
    wheel_spinning_friction: float = 0.002
    """assumed: a little torsional friction of the contact patch, so steering on the spot
    is not free."""
    restitution: float = 0.0
    """assumed: soil does not bounce."""


@dataclass(frozen=True, slots=True)
class PhysicsParams:
    """Integration of the pybullet world (DIRECT mode)."""

    step_s: float = 1.0 / 100.0
    """assumed, because 100 Hz divides the 50 Hz SYNC (2 substeps) and 10–100 Hz cycles,
    is stable with the wheels' reflected inertia, and passes the same behaviour tests as
    200 Hz (speed, turn radius, step, slopes) at twice the speed: ~80× real time on
    ``marsyard`` physics only (measured, 2 shared cores)."""
    solver_iterations: int = 20
    """assumed: enough for the rocker-bogie chain and the wheel motors to converge
    (measured: 10 iterations drift in heading on rough ground, 20 do not)."""
    gravity_m_s2: float = 9.81
    """assumed Earth gravity: the Mars Yard is on Earth, and so was Rocky 7."""


@dataclass(frozen=True, slots=True)
class WheelDriveParams:
    """A wheel drive: DC motor, gearbox, encoder, current and thermal limits."""

    gear_ratio: float = 150.0
    """assumed: 0.1 m/s needs 1.54 rad/s at the wheel, 231 rad/s (2,200 rpm) at the motor.
    The drivers' default ``encoder_ticks_per_wheel_rev`` (9,600) assumes this ratio."""
    gear_efficiency: float = 0.7
    """assumed: a planetary gearhead of three stages."""
    torque_constant_nm_a: float = 0.0143
    """assumed: a ~26 mm DC motor of a speed winding (catalogue value of that class), so
    that the 12 V pack turns the wheel at 0.36 m/s: the issue "End to end" drives at up to
    0.3 m/s, three times the paper's speed. The wheels still get their torque through the
    current limit (climbing a step of a wheel radius takes ~4 N·m at the front wheel,
    measured in the plant)."""
    winding_resistance_ohm: float = 0.75
    """assumed: same motor class; resistance scales with the square of the winding's
    torque constant (stall current 16 A at 12 V, far above the 4 A limit)."""
    bus_voltage_v: float = 12.0
    """assumed: a 10-cell NiCad pack (the paper says NiCad batteries)."""
    current_limit_a: float = 4.0
    """assumed: the drive's current limit; gives the wheel torque limit below (the same
    6 N·m and the same I²R heating, 12 W, as a torque winding at 2 A)."""
    rotor_inertia_kg_m2: float = 1.0e-6
    """assumed: rotor plus first gear stage of a ~26 mm motor (catalogue rotors are
    5–10 g·cm²); seen at the wheel as rotor × ratio² = 0.0225 kg·m², 26× the wheel's own.
    It also keeps pybullet's velocity motors converged (measured: wheel speeds within
    1 % of target in turns, 4 % without)."""
    encoder_counts_per_motor_rev: int = 64
    """assumed: a 16-line magnetic encoder read in quadrature (×4)."""
    max_wheel_speed_rad_s: float = 5.6
    """assumed: the 12 V no-load speed (V / kt = 840 rad/s at the motor) over the gear:
    0.36 m/s at the rim, above the 0.3 m/s of the fastest experiment."""
    thermal_resistance_k_w: float = 20.0
    """assumed: winding to ambient of a small motor (winding–housing + housing–air)."""
    thermal_time_constant_s: float = 25.0
    """assumed: a lumped winding+housing time constant short enough that a stalled wheel
    overheats in seconds to tens of seconds (I²R = 12 W at the 4 A limit: +240 K steady
    state, 100 °C after ~10 s stalled)."""
    ambient_temperature_c: float = 20.0
    """assumed: the Mars Yard on a mild day."""
    over_temperature_c: float = 100.0
    """assumed: winding limit that trips EMCY over-temperature (class-B insulation has
    margin above it)."""
    over_temperature_warning_c: float = 85.0
    """assumed: the status frame's over-temperature warning flag."""
    command_timeout_s: float = 0.2
    """DESIGN §4: no valid command for 200 ms stops the wheel, EMCY command-timeout."""
    idle_drag_torque_nm: float = 0.5
    """assumed: what back-driving the de-energised 150:1 gearhead and motor takes at the
    wheel (bearing and gear friction, ~8 % of the torque limit): a released rover rolls
    to rest on flat ground within ~0.1 s from 0.2 m/s and holds on slopes up to ~17°."""

    @property
    def reflected_inertia_kg_m2(self) -> float:
        """Rotor inertia seen at the wheel axle: rotor × gear ratio²."""
        return self.rotor_inertia_kg_m2 * self.gear_ratio * self.gear_ratio

    @property
    def ticks_per_wheel_rev(self) -> int:
        """Encoder ticks per wheel revolution: 64 × 150 = 9,600."""
        return round(self.encoder_counts_per_motor_rev * self.gear_ratio)

    @property
    def rad_per_tick(self) -> float:
        """Wheel angle of one encoder tick."""
        return 2.0 * math.pi / self.ticks_per_wheel_rev

    @property
    def max_wheel_torque_nm(self) -> float:
        """Wheel torque at the current limit: kt × I_max × gear × efficiency ≈ 6.0 N·m."""
        return (
            self.torque_constant_nm_a
            * self.current_limit_a
            * self.gear_ratio
            * self.gear_efficiency
        )

    def current_for_wheel_torque_a(self, wheel_torque_nm: float) -> float:
        """Motor current that produces ``wheel_torque_nm`` at the wheel (signed)."""
        return wheel_torque_nm / (
            self.torque_constant_nm_a * self.gear_ratio * self.gear_efficiency
        )


@dataclass(frozen=True, slots=True)
class SteerDriveParams:
    """A front-wheel steering drive: a position loop with a rate and torque limit."""

    max_torque_nm: float = 10.0
    """assumed: a worm-geared actuator, which side loads cannot back-drive: well above the
    ~1.5 N·m that turns a loaded front wheel on the spot. With 3 N·m a rock brushing a
    front wheel turned it to its stop (measured in a closed loop on fig13)."""
    max_rate_rad_s: float = 1.0
    """assumed: a slow worm-gear actuator; full lock (1.5 rad) in 1.5 s."""
    position_tolerance_rad: float = 0.01
    """assumed: the drive reports 'at target' within this."""
    command_timeout_s: float = 0.2
    """DESIGN §4."""


@dataclass(frozen=True, slots=True)
class ImuParams:
    """Rate gyro and accelerometer tilt (a 1990s-class vibrating-structure gyro)."""

    gyro_noise_density_rad_s_sqrt_hz: float = 0.0009
    """assumed: ~0.05 °/s/√Hz, the noise the paper's Fig. 4 shows (signal and noise are
    hard to tell apart in slow turns)."""
    gyro_bias_rad_s: float = 0.005
    """assumed: ~0.3 °/s turn-on bias, what the pilot's bias compensation must remove."""
    gyro_bias_random_walk_rad_s_sqrt_s: float = 0.00002
    """assumed: rate-grade bias instability (rate-grade gyros drift 10–1000 °/h; ARW
    above 0.5 °/√h, IEEE Sensors 2013 tutorial "Interface Circuits and Systems for
    Inertial Sensors"): the bias wanders by 130 °/h (σ) over the 1,000 s of fig13 and
    250 °/h in an hour, the upper half of that class. (2e-4, the earlier figure, wandered
    by 2,500 °/h in an hour, beyond any gyro class.)"""
    gyro_quantum_rad_s: float = 0.0001
    """the DBC's IMU_RATE resolution (0.0001 rad/s per bit)."""
    gyro_range_rad_s: float = 3.2767
    """the DBC's IMU_RATE range."""
    tilt_noise_rad: float = 0.002
    """assumed: accelerometer tilt noise per sample (~0.1°)."""
    tilt_quantum_rad: float = 0.0001
    """the DBC's IMU_TILT resolution."""
    temperature_c: float = 25.0
    """assumed: the IMU's board temperature."""


@dataclass(frozen=True, slots=True)
class CameraParams:
    """The hazard stereo pair under the solar panel (paper section 6: 0–1.5 m range).

    ``x_m, y_m, z_m`` is the left camera in the body frame; the right camera is
    ``baseline_m`` to its right. Both look straight ahead, pitched down by ``pitch_rad``.
    The vertical field of view is chosen so the image spans ground from just past the
    front wheels to ~1.6 m ahead of the cameras.
    """

    width_px: int = 320
    """issue vcan_sim item 5: 320×240 grey by default."""
    height_px: int = 240
    """issue vcan_sim item 5."""
    vertical_fov_rad: float = math.radians(64.0)
    """assumed: with the 36° tilt the rays span 4°–68° below the horizon: ground from
    0.12 m ahead of the cameras (body x 0.37 m, 7 cm past the front edge) outwards, and at
    the grid's far edge (1.55 m ahead of the cameras) the view still reaches 0.18 m above
    the ground, so a rock's part above the obstacle height is seen in every row of the
    grid (docs/parameters.md: the earlier 40°/60° aim saw only 2 cm up there)."""
    pitch_rad: float = math.radians(36.0)
    """assumed: tilt down (positive nose down, as pilot.stereo_frame.CameraPose); see
    ``vertical_fov_rad``."""
    baseline_m: float = 0.07
    """assumed: keeps the nearest ground (depth 0.27 m) within 64 disparities at
    fx = 192 px, and 1.5 m ground at ~10 px (5 % ≈ 0.5 px)."""
    x_m: float = 0.25
    """assumed: at the front face of the body box, under the panel."""
    y_m: float = 0.035
    """assumed: the pair is centred on the body's axis (left camera half a baseline left)."""
    z_m: float = 0.29
    """assumed: under the solar panel (panel bottom at 0.32 m)."""
    near_m: float = 0.03
    """render clip plane."""
    far_m: float = 8.0
    """render clip plane; beyond it pixels are sky (depth invalid)."""
    ambient_light: float = 0.6
    """TinyRenderer lighting: ambient coefficient (high: no hard shadows to confuse SGBM)."""
    diffuse_light: float = 0.5
    """TinyRenderer lighting: diffuse coefficient."""

    @property
    def fy_px(self) -> float:
        """Focal length in pixels from the vertical field of view."""
        return (self.height_px / 2.0) / math.tan(self.vertical_fov_rad / 2.0)

    @property
    def fx_px(self) -> float:
        """Square pixels: fx equals fy."""
        return self.fy_px

    @property
    def cx_px(self) -> float:
        """Principal point, OpenCV convention (pixel centres at integers)."""
        return (self.width_px - 1) / 2.0

    @property
    def cy_px(self) -> float:
        """Principal point, OpenCV convention."""
        return (self.height_px - 1) / 2.0


@dataclass(frozen=True, slots=True)
class TerrainRenderParams:
    """How the terrain is drawn for the cameras (not how it collides)."""

    tile_m: float = 2.0
    """assumed: the ground is drawn as textured mesh tiles of 2 × 2 m that exist only
    near the cameras (created on demand, removed when far: every body in the world costs
    each physics step), so neither rendering nor physics grows with the map."""
    texture_px: int = 512
    """assumed: 512² texels over a 2 m tile (4 mm, finer than a pixel's 5–8 mm footprint
    at 1 m) so stereo matching finds texture everywhere."""
    visible_radius_m: float = 3.0
    """assumed: ground within this of the view's centre (1 m ahead of the cameras) is
    drawn; rocks farther away get alpha 0, which TinyRenderer skips at no cost. The
    cameras see ground to ~1.6 m ahead (more up a slope); beyond the radius is sky."""


@dataclass(frozen=True, slots=True)
class RoverParams:
    """All parameters of the simulated rover; ``DEFAULT_PARAMS`` is the documented set."""

    geometry: GeometryParams = field(default_factory=GeometryParams)
    chassis: ChassisParams = field(default_factory=ChassisParams)
    contact: ContactParams = field(default_factory=ContactParams)
    physics: PhysicsParams = field(default_factory=PhysicsParams)
    wheel_drive: WheelDriveParams = field(default_factory=WheelDriveParams)
    steer_drive: SteerDriveParams = field(default_factory=SteerDriveParams)
    imu: ImuParams = field(default_factory=ImuParams)
    camera: CameraParams = field(default_factory=CameraParams)
    terrain_render: TerrainRenderParams = field(default_factory=TerrainRenderParams)


DEFAULT_PARAMS = RoverParams()
