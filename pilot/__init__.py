"""The MORCA piloting layer of the paper: pure logic, no I/O, no threads, time passed in."""
