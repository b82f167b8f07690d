"""The simulated Rocky 7 and what runs against it, in four rooms (``docs/architecture.md``).

- ``vcan_sim.scenarios``: scenario files, their model and reader;
- ``vcan_sim.plant``: the pybullet rover, its emulated electronics, ``morca sim``;
- ``vcan_sim.harness``: rigs wiring plant and pilot, the ground station, recording;
- ``vcan_sim.demo``: ``morca demo``, its report and plots.

Each room imports only the rooms before it; nothing imports the demo.
"""
