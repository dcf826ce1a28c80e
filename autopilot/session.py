"""What the daemon persists about its session so that a restart after a crash comes back safe: whether it was
armed, in which mode, and whether it stopped cleanly. Written atomically (drivers.atomic_file) only when one
of them changes, so a SIGKILL at any moment leaves the last state whole.

At start (autopilot.__main__): a session that ended armed and not cleanly (the process was killed, the
computer lost power, the daemon crashed) means the vehicle is at sea with nobody driving it: the daemon arms
and enters SURFACE, and says so. A clean stop (SIGTERM, the simulator's end) is the operator's decision: the
daemon comes back disarmed, as after any start. Explicit --arm / --mode win over both."""
from __future__ import annotations

import json
from pathlib import Path

from drivers.atomic_file import remove_stale_temporaries, write_atomic


class SessionStore:
    def __init__(self, path: Path | str | None) -> None:
        self.path = None if path is None else Path(path)
        self._last: tuple | None = None

    def load(self) -> dict:
        """The previous session's record ({} if none or unreadable: an unreadable record is no evidence of a
        crash, so the daemon starts as usual)."""
        if self.path is None or not self.path.exists():
            return {}
        remove_stale_temporaries(self.path)
        try:
            doc = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return {}
        return doc if isinstance(doc, dict) else {}

    def record(self, armed: bool, mode: str, clean: bool = False) -> None:
        """Persist (armed, mode, clean) if it differs from the last record written."""
        state = (bool(armed), str(mode), bool(clean))
        if self.path is None or state == self._last:
            return
        body = {"format": "auv-autopilot session", "armed": state[0], "mode": state[1], "clean_stop": state[2]}
        write_atomic(self.path, (json.dumps(body) + "\n").encode())
        self._last = state


def crashed_while_armed(record: dict) -> bool:
    return record.get("armed") is True and record.get("clean_stop") is False
