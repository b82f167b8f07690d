"""The Rocky 7 URDF generated from the plant's parameters, and loading it into pybullet."""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence

import pybullet as pb

from vcan_sim.plant.params import RoverParams


def load_urdf(client: int, urdf: str) -> int:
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
    if 2 * float(f"{i_other:.6g}") < float(f"{i_axle:.6g}"):  # rounding broke the inequality
        i_other = float(f"{i_axle / 2.0:.6g}") * (1 + 1e-5)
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
