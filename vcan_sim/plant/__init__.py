"""The plant: the pybullet Rocky 7 on its terrain, its cameras and emulated electronics on
one CAN bus, and ``morca sim``, which runs them as a process."""

import contextlib

from vcan_sim.plant.quiet_import import import_pybullet_quietly

with contextlib.suppress(ImportError):  # no sim extra: morca sim and morca demo say so
    import_pybullet_quietly()  # before any module of the plant imports it
