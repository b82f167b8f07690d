"""The plant: the pybullet Rocky 7 on its terrain, its cameras and emulated electronics on
one CAN bus, and ``morca sim``, which runs them as a process."""
