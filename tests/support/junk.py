"""Junk for the rover's CAN, as issue 18 sent it: random ids, bad CRCs, wrong lengths,
replays, spoofed WHEEL_STATUS / IMU frames with a bad CRC, remote and 29-bit frames."""

from __future__ import annotations

import random
from collections.abc import Sequence

import can

from drivers.codec import Codec

SPOOFED = ("WHEEL_STATUS_LF", "WHEEL_STATUS_RR", "IMU_RATE", "IMU_TILT")


def junk_frames(
    codec: Codec, count: int, *, seed: int, replay_from: Sequence[can.Message] = ()
) -> list[can.Message]:
    """``count`` junk frames drawn from ``seed``; replays copy ``replay_from``."""
    rng = random.Random(seed)
    out: list[can.Message] = []
    for _ in range(count):
        kind = rng.randrange(6)
        if kind == 0:  # a random standard id (most are unknown to the DBC)
            data = bytes(rng.randrange(256) for _ in range(8))
            out.append(
                can.Message(arbitration_id=rng.randrange(0x800), data=data, is_extended_id=False)
            )
        elif kind == 1:  # a known id with a bad CRC
            name = rng.choice((*SPOOFED, "WHEEL_CMD_LF", "STEER_CMD_RF"))
            info = codec.info(name)
            data = bytes(rng.randrange(256) for _ in range(info.length))
            out.append(can.Message(arbitration_id=info.frame_id, data=data, is_extended_id=False))
        elif kind == 2:  # a known id, the wrong length
            info = codec.info(rng.choice(("WHEEL_CMD_LM", "WHEEL_STATUS_LM", "SYNC")))
            length = rng.choice([n for n in range(9) if n != info.length])
            out.append(
                can.Message(arbitration_id=info.frame_id, data=bytes(length), is_extended_id=False)
            )
        elif kind == 3 and replay_from:  # a replay, unchanged
            old = rng.choice(list(replay_from))
            out.append(
                can.Message(
                    arbitration_id=old.arbitration_id, data=bytes(old.data), is_extended_id=False
                )
            )
        elif kind == 4:  # a 29-bit frame
            out.append(
                can.Message(
                    arbitration_id=rng.randrange(1 << 29), data=bytes(8), is_extended_id=True
                )
            )
        else:  # a remote frame on a command id
            info = codec.info("WHEEL_CMD_RM")
            out.append(
                can.Message(
                    arbitration_id=info.frame_id, is_remote_frame=True, dlc=8, is_extended_id=False
                )
            )
    return out
