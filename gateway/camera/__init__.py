"""``morca camera``: real stereo cameras to the pilot's stereo stream (docs/camera.md)."""
