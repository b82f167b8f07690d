"""The Foxglove view of a rover: MCAP recordings and a live WebSocket server.

``RoverView`` turns the documented zenoh messages (``docs/telemetry.md``, the stereo wire
format, ``sim/truth``) and the CAN frames decoded by the DBC into Foxglove-schema channels
on a ``foxglove.Context``; an MCAP writer and a WebSocket server are sinks of that
context (``docs/visualization.md``). Needs ``foxglove-sdk`` (the ``viz`` extra).
"""
