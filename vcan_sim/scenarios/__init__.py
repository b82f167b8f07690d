"""Scenario files: the world, the start, the mission and the faults of one simulated run
(``docs/scenarios.md``); the shipped ones are the ``*.toml`` files beside this module."""
