"""Signal layouts compiled once from the cantools database: physical values <-> a payload int.

Each signal is turned once into a ``SignalLayout`` (bit position, width, signedness, scale
and offset, all taken from the cantools signal) and a payload is one little-endian
integer (``int.from_bytes(data, "little")``), packed and unpacked with shifts and masks
(why: ``docs/can-protocol.md``, "Codec speed").

The arithmetic is cantools' own, so the results are the same values and bytes:

- physical -> raw: ``round(value)`` for an identity conversion (scale 1, offset 0),
  ``round((value - offset) / scale)`` for a linear one, and for integer scale and offset
  the exact quotient when it divides (cantools' ``LinearIntegerConversion``);
- raw -> physical: the raw int for an identity conversion, ``raw * scale + offset``
  otherwise (choices are never decoded: the codec asks for numbers);
- a raw value outside the signal's bits is an ``OverflowError``, and a value that is not
  an ``int`` or ``float`` a ``TypeError``, where cantools would raise too.

``tests/unit/test_codec_layout.py`` proves it against cantools' encode and decode for
every message of the DBC. The layouts cover what the protocol uses: little-endian
integer signals. A big-endian, float or multiplexed signal is a ``ValueError`` here, which
``drivers.codec`` reports as a ``DbcError`` when it loads the DBC.

>>> import cantools
>>> db = cantools.database.load_string(
...     'BO_ 1 M: 2 N\\n SG_ v : 0|12@1- (0.5,0) [-1024|1023.5] "" N\\n'
...     ' SG_ f : 12|4@1+ (1,0) [0|15] "" N\\n', database_format="dbc")
>>> layout = MessageLayout.of(db.get_message_by_name("M").signals)
>>> word = layout.pack({"v": -1.5, "f": 9})
>>> word.to_bytes(2, "little").hex()
'fd9f'
>>> layout.unpack(word)
{'v': -1.5, 'f': 9}
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

SignalValue = float | int
_NUMBERS = (int, float)


@dataclass(frozen=True, slots=True)
class SignalLayout:
    """One integer signal as it sits in a little-endian payload int.

    ``scale`` and ``offset`` are cantools' own objects (an int or a float), so that the
    arithmetic, and the type of a decoded value, are the ones cantools would give.
    """

    name: str
    shift: int
    """Bit position of the signal's least significant bit (the DBC start bit)."""
    mask: int
    """As many one bits as the signal is wide."""
    sign_bit: int
    """0 for an unsigned signal; else its top bit, set in negative raw values."""
    raw_min: int
    raw_max: int
    scale: int | float
    offset: int | float
    identity: bool
    """Scale 1 and offset 0: the physical value is the raw value."""
    integer_scaling: bool
    """Integer scale and offset: encoded by exact division where it divides."""

    @classmethod
    def of(cls, signal: Any) -> SignalLayout:
        """The layout of a cantools ``Signal``; ValueError for what it cannot hold."""
        if signal.byte_order != "little_endian":
            raise ValueError(f"{signal.name}: only little-endian signals are supported")
        if signal.is_float:
            raise ValueError(f"{signal.name}: float signals are not supported")
        if signal.multiplexer_ids or signal.is_multiplexer:
            raise ValueError(f"{signal.name}: multiplexed signals are not supported")
        width: int = signal.length
        scale, offset = signal.conversion.scale, signal.conversion.offset
        identity = scale == 1 and offset == 0
        # cantools (BaseConversion.factory) uses int arithmetic when both are integral.
        integer_scaling = not identity and _is_integral(scale) and _is_integral(offset)
        if integer_scaling:
            scale, offset = int(scale), int(offset)
        signed = bool(signal.is_signed)
        return cls(
            name=signal.name,
            shift=signal.start,
            mask=(1 << width) - 1,
            sign_bit=1 << (width - 1) if signed else 0,
            raw_min=-(1 << (width - 1)) if signed else 0,
            raw_max=(1 << (width - 1)) - 1 if signed else (1 << width) - 1,
            scale=scale,
            offset=offset,
            identity=identity,
            integer_scaling=integer_scaling,
        )

    def pack(self, value: SignalValue) -> int:
        """``value`` (physical, DBC units) as raw bits in place in a payload int.

        TypeError for a value that is not an int or a float (as cantools), OverflowError
        for a raw value that does not fit the signal's bits (as bitstruct).
        """
        if not isinstance(value, _NUMBERS):
            raise TypeError(f"{self.name}: cannot encode a {type(value).__name__}")
        if self.identity:
            raw = round(value)
        elif self.integer_scaling:
            raw = _integer_scaled_raw(value, self.scale, self.offset)
        else:
            raw = round((value - self.offset) / self.scale)
        if not self.raw_min <= raw <= self.raw_max:
            raise OverflowError(f"{self.name}: raw value {raw} does not fit in its bits")
        return (raw & self.mask) << self.shift

    def unpack(self, word: int) -> SignalValue:
        """The signal's physical value (DBC units) in the payload int ``word``."""
        raw = (word >> self.shift) & self.mask
        if raw & self.sign_bit:
            raw -= self.sign_bit << 1
        return raw if self.identity else raw * self.scale + self.offset


def _is_integral(value: int | float) -> bool:
    return isinstance(value, int) or float(value).is_integer()


def _integer_scaled_raw(value: SignalValue, scale: int | float, offset: int | float) -> int:
    """cantools' ``LinearIntegerConversion``: the exact quotient when it divides."""
    shifted = value - offset
    quotient, remainder = divmod(shifted, scale)
    return round(quotient if remainder == 0 else shifted / scale)


class MessageLayout:
    """The signals of one frame, packed into and unpacked from one little-endian int."""

    __slots__ = ("signals",)

    def __init__(self, signals: Iterable[SignalLayout]) -> None:
        self.signals = tuple(signals)

    @classmethod
    def of(cls, signals: Iterable[Any]) -> MessageLayout:
        """The layout of these cantools signals (ValueError for what it cannot hold)."""
        return cls(SignalLayout.of(s) for s in signals)

    def pack(self, values: Mapping[str, SignalValue]) -> int:
        """The payload int holding ``values`` (physical, DBC units) of every signal.

        KeyError for a missing signal, else as ``SignalLayout.pack``.
        """
        word = 0
        for signal in self.signals:
            word |= signal.pack(values[signal.name])
        return word

    def unpack(self, word: int) -> dict[str, SignalValue]:
        """Every signal of the payload int ``word``, physical (DBC units)."""
        return {signal.name: signal.unpack(word) for signal in self.signals}
