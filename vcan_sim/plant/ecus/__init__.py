"""Emulated Rocky 7 electronics: the nodes of ``dbc/rocky7.dbc`` that the plant puts on the
bus (six wheel drives, two steering drives, an IMU), and the pure models inside them."""
