"""The rover's CAN side: bus from configuration, DBC codec, one module per device."""
