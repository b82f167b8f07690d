"""A larger rover: six wheels on a rocker-bogie with the wheel layout of NASA JPL's Open
Source Rover (OSR).

Source of the OSR numbers: ``ROS/osr_bringup/config/physical_properties.yaml`` of
github.com/nasa-jpl/osr-rover-code: ``d1`` 0.184 m (centre to the corner wheels across),
``d2 = d3`` 0.267 m (centre to the rear and front axles), ``d4`` 0.2556 m (centre to the
middle wheels across), wheel radius 0.075 m. The OSR steers its four corner wheels; this
rover, like Rocky 7 and the pilot's wheel coordination, steers its two front wheels, and
Morca's kinematic model has one track for all six wheels: it takes the OSR's widest, the
middle wheels' 2·d4 = 0.511 m (0.368 m between the OSR's corner wheels). Everything not
in that file is assumed, scaled from Rocky 7 (``vcan_sim.plant.params``), and says so.
"""

from __future__ import annotations

import math

from vcan_sim.plant.params import CameraParams, ChassisParams, GeometryParams, RoverParams

OSR_GEOMETRY = GeometryParams(
    wheel_radius_m=0.075,  # OSR wheel_radius
    wheel_width_m=0.06,  # assumed
    track_m=0.511,  # OSR 2·d4 (one track for all six wheels, see the module docstring)
    wheel_x_m=(0.267, 0.0, -0.267),  # OSR d3, middle wheels at the centre, -d2
    bogie_pivot_x_m=-0.1335,  # assumed: midway between middle and rear axles, as Rocky 7
    steer_limit_rad=1.5,  # assumed, as Rocky 7
)

OSR_CHASSIS = ChassisParams(
    total_mass_kg=18.0,  # assumed: a heavier rover than Rocky 7's 15.7 kg
    envelope_m=(0.70, 0.58, 0.40),  # the wheels span 0.684 m × 0.571 m
    body_box_m=(0.50, 0.34, 0.14),  # assumed, between the rockers (y ±0.21)
    body_center_z_m=0.27,  # assumed: 20 cm ground clearance under the body box
    panel_box_m=(0.60, 0.50, 0.01),  # assumed: the top of the envelope
    panel_center_z_m=0.395,
    wheel_mass_kg=0.50,  # assumed
    steer_mass_kg=0.20,  # assumed
    rocker_mass_kg=1.0,  # assumed
    bogie_mass_kg=0.60,  # assumed
    rocker_pivot_x_m=0.0,  # equal static load: front axle 0.267 and bogie pivot -0.1335 ×2
    rocker_pivot_y_m=0.21,  # just inside the wheels (inner face at y 0.226)
    rocker_pivot_z_m=0.15,  # 7.5 cm above the axles, as Rocky 7
    bogie_pivot_z_m=0.13,  # 5.5 cm above the axles, as Rocky 7
    body_com_z_m=0.24,  # assumed: low in the body box
)

OSR_CAMERA = CameraParams(
    x_m=0.27,  # assumed: at the body box's front face, under the panel
    z_m=0.36,  # assumed: 3 cm under the panel; the 64° view tilted 36° down sees ground
    # from body x 0.42 m (7 cm past the front edge at 0.35 m, as Rocky 7's) outwards
    pitch_rad=math.radians(36.0),
)

OSR_PARAMS = RoverParams(geometry=OSR_GEOMETRY, chassis=OSR_CHASSIS, camera=OSR_CAMERA)
"""The plant's OSR-sized rover; the rest (drives, contact, IMU, physics) as Rocky 7."""

__all__ = ["OSR_PARAMS"]
