"""Ground-station links of the vehicle: pymavlink connections (udpout:, udpin:, tcpin:) that never block, log
both directions to a .tlog, and sign / check signatures when a MAVLink 2 key is configured."""
from __future__ import annotations

import os
import stat
import time
from collections.abc import Callable, Iterable
from typing import Any

from drivers.mavlink_link import drain, link_state, open_link
from drivers.mavlink_signing import SignaturePolicy
from drivers.tlog import TlogWriter

GCS_SCHEMES = ("udpout", "udpin", "tcpin")


def load_signing_key(path) -> bytes:
    """A 32-byte MAVLink 2 signing key from a file of 64 hex digits (ValueError naming the file otherwise). The
    file must be the owner's alone, as ssh asks of a private key: a key that group or others can read (or write)
    is refused, since anyone who reads it can sign commands to the vehicle."""
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the signing key ({exc.strerror})") from None
    if mode & 0o077:
        raise ValueError(f"{path}: the signing key is open to group or others (mode {stat.S_IMODE(mode):04o}); "
                         f"chmod 600 {path}")
    text = open(path, encoding="ascii").read().strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f"{path}: the signing key must be 64 hex digits") from None
    if len(key) != 32:
        raise ValueError(f"{path}: the signing key must be 32 bytes (64 hex digits), got {len(key)}")
    return key


class GcsLink:
    """One ground-station connection. `receive()` returns the messages pending now (bad packets counted in
    `bad_packets`, signature rejections in `signature_rejected`); `send(msg)` packs (signing if enabled), writes
    and logs. With a key, messages whose id `may_be_unsigned` accepts pass unsigned; all others must be signed
    while `signing_required()` (drivers.mavlink_signing.SignaturePolicy: refusals counted by reason)."""

    def __init__(self, url: str, *, system_id: int, component_id: int = 1, tlog: TlogWriter | None = None,
                 signing_key: bytes | None = None, may_be_unsigned: Callable[[int], bool] | None = None,
                 signing_required: Callable[[], bool] = lambda: True) -> None:
        scheme = url.split(":", 1)[0]
        if scheme not in GCS_SCHEMES:
            raise ValueError(f"ground-station URL {url!r}: expected udpout:, udpin: or tcpin:")
        self.url = url
        self.link = open_link(url, source_system=system_id, source_component=component_id)
        self.mav = self.link.mav
        self.tlog = tlog
        self.signed = signing_key is not None
        self.signing: SignaturePolicy | None = None
        if signing_key is not None:
            self.signing = SignaturePolicy(signing_key, may_be_unsigned or (lambda _id: False), signing_required)
            self.link.setup_signing(signing_key, sign_outgoing=True)
            self.signing.attach(self.mav)
        self.sent = 0
        self.received = 0
        self.send_errors = 0

    @property
    def bad_packets(self) -> int:
        """Malformed packets (bad CRC, truncated, junk) and signature rejections."""
        return link_state(self.link).bad_packets

    @property
    def signature_rejected(self) -> int:
        """Messages refused for their signature (none, bad, replayed or stale)."""
        return sum(self.signing.refused.values()) if self.signing is not None else 0

    @property
    def signing_refused(self) -> dict[str, int]:
        return dict(self.signing.refused) if self.signing is not None else {}

    @property
    def unsigned_accepted(self) -> int:
        return self.signing.unsigned_accepted if self.signing is not None else 0

    def receive(self) -> list[Any]:
        msgs = drain(self.link, post=False)
        if self.tlog is not None and msgs:
            now = time.time()
            for m in msgs:
                buf = m.get_msgbuf()
                if buf:
                    self.tlog.write(bytes(buf), now)
        self.received += len(msgs)
        return msgs

    def send(self, msg: Any) -> None:
        try:
            self.mav.send(msg)
        except OSError:  # a GCS that went away (ECONNREFUSED on udpout) must not stop the vehicle
            self.send_errors += 1
            return
        self.sent += 1
        if self.tlog is not None:
            self.tlog.write(bytes(msg.get_msgbuf()))

    def send_all(self, msgs: Iterable[Any]) -> None:
        for m in msgs:
            self.send(m)

    def close(self) -> None:
        self.link.close()
