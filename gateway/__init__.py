"""Links to the outside world (MAVLink, Zenoh) and the service runtime of `morca pilot`."""
