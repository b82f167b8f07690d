"""The pybullet Rocky 7 plant, its emulated electronics and stereo cameras."""
