"""The vehicle's check of incoming MAVLink 2 signatures, and its policy for unsigned messages.

pymavlink's own `MAVLink.check_signature` records a stream's time stamp before it checks the signature, so a
forged packet (any bytes, a time stamp far in the future) locks the real ground station's stream out until
that time; and its refusals are one counter. This check follows the MAVLink 2 signing specification in the
order ArduPilot uses: the signature first (SHA-256 of key + packet, first 48 bits), then the time stamp of the
(link id, system, component) stream: not newer than the stream's last one -> "replay"; a new stream more than
60 s behind the vehicle's clock -> "stale". Only a packet that passes both moves the stream's time stamp and
the vehicle's own signing clock forward.

A packet that fails (or carries no signature) is then judged by its message id: a read-only message
(`may_be_unsigned`) passes, so a ground station without the key can still watch; a state-changing one is
refused and counted by reason, except an unsigned one while `required()` is False (the "optional" policy,
for setting up a ground station: accepted and counted in `unsigned_accepted`). A badly signed or replayed
packet is refused whatever the policy."""
from __future__ import annotations

import hashlib
import struct
from collections.abc import Callable
from typing import Any

REASONS = ("unsigned", "bad_signature", "replay", "stale")
NEW_STREAM_WINDOW = 60 * 100_000  # a new stream may start 60 s behind the vehicle's clock (units of 10 us)
_TIMESTAMP = struct.Struct("<IH")


class SignaturePolicy:
    """Installed on a pymavlink MAVLink object by `attach`; `refused` counts by reason."""

    def __init__(self, key: bytes, may_be_unsigned: Callable[[int], bool],
                 required: Callable[[], bool] = lambda: True) -> None:
        if len(key) != 32:
            raise ValueError("a MAVLink 2 signing key has 32 bytes")
        self.key = bytes(key)
        self.may_be_unsigned = may_be_unsigned
        self.required = required
        self.refused = dict.fromkeys(REASONS, 0)
        self.unsigned_accepted = 0  # state-changing messages accepted unsigned under the optional policy
        self.stream_timestamps: dict[tuple[int, int, int], int] = {}
        self._failure: str | None = None  # why the signature of the packet being decoded failed

    def attach(self, mav: Any) -> None:
        """Replace `mav`'s signature check with this one (the instance attribute shadows the method) and route
        its unsigned / failed packets through `allow`."""
        mav.check_signature = lambda msgbuf, sys_id, comp_id: self.check(mav, msgbuf, sys_id, comp_id)
        mav.signing.allow_unsigned_callback = lambda _mav, msg_id: self.allow(msg_id)

    def check(self, mav: Any, msgbuf: bytes | bytearray, sys_id: int, comp_id: int) -> bool:
        """True if the signed packet `msgbuf` (header ... CRC, link id, time stamp, signature) is authentic and
        new; else False with the reason kept for `allow`."""
        self._failure = None
        digest = hashlib.sha256(self.key + bytes(msgbuf[:-6])).digest()[:6]
        if digest != bytes(msgbuf[-6:]):
            self._failure = "bad_signature"
            return False
        lo, hi = _TIMESTAMP.unpack(bytes(msgbuf[-12:-6]))
        stamp = lo | (hi << 32)
        stream = (msgbuf[-13], sys_id, comp_id)
        last = self.stream_timestamps.get(stream)
        if last is not None and stamp <= last:
            self._failure = "replay"
            return False
        if last is None and stamp + NEW_STREAM_WINDOW < mav.signing.timestamp:
            self._failure = "stale"
            return False
        self.stream_timestamps[stream] = stamp
        mav.signing.timestamp = max(mav.signing.timestamp, stamp)
        return True

    def allow(self, msg_id: int) -> bool:
        """The verdict on a packet without a valid signature (pymavlink's allow_unsigned_callback)."""
        failure, self._failure = self._failure or "unsigned", None
        if self.may_be_unsigned(msg_id):
            return True
        if failure == "unsigned" and not self.required():
            self.unsigned_accepted += 1
            return True
        self.refused[failure] += 1
        return False
