"""The harness: rigs that wire the plant and ``morca pilot`` together (in one process or
as processes in a private network namespace), one ground station, and the recording of
a run."""
