"""The CiA 402 drive profile over CANopen (``docs/drives.md``), on the ``canopen`` library."""
