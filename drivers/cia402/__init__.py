"""The CiA 402 drive profile over CANopen (``docs/drives.md``), on the ``canopen`` library."""

import logging

# The library logs every SDO transfer and PDO mapping step at INFO: a journal at INFO would
# get hundreds of lines per start-up. Its warnings and errors still come through.
logging.getLogger("canopen").setLevel(logging.WARNING)
