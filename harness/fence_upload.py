"""The launcher as a ground station uploading a geofence: the scenario's chart goes to the autopilot as its fence
(mission protocol, mission_type FENCE) before the run starts, instead of a rewritten autopilot config. The items
are LOCAL_NED (m * 1e4), which give back the chart's own numbers exactly, so the homing plan is the one the
chart file gives (autopilot.gcs.fence)."""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

FENCE = 1  # MAV_MISSION_TYPE_FENCE
MAV_MISSION_ACCEPTED = 0
RESEND_S = 1.0


class FenceUploadError(RuntimeError):
    pass


def upload_items(link: Any, drain: Callable[[Any], list], target_system: int,
                 items: Sequence[tuple[int, int, float, int, int]], mission_type: int = FENCE,
                 timeout_s: float = 10.0, on_message: Callable[[Any], None] | None = None) -> int:
    """Upload `items`, rows (command, frame, param1, x, y) of configs.geofence, with the mission protocol:
    MISSION_COUNT, each MISSION_REQUEST_INT answered with its MISSION_ITEM_INT, until the vehicle's
    MISSION_ACK. Returns the number of items; FenceUploadError for a refusal (with its result) or no answer in
    timeout_s. Messages that are not part of the transfer go to on_message (the launcher's progress)."""
    deadline = time.monotonic() + timeout_s
    sent_count_at = -RESEND_S
    answered = False
    while time.monotonic() < deadline:
        now = time.monotonic()
        if not answered and now - sent_count_at >= RESEND_S:  # the count, again until the vehicle asks
            link.mav.mission_count_send(target_system, 1, len(items), mission_type)
            sent_count_at = now
        for m in drain(link):
            kind = m.get_type()
            if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and m.mission_type == mission_type:
                answered = True
                if 0 <= m.seq < len(items):
                    command, frame, p1, x, y = items[m.seq]
                    link.mav.mission_item_int_send(target_system, 1, m.seq, frame, command, 0, 0, p1, 0.0, 0.0,
                                                   0.0, x, y, 0.0, mission_type)
            elif kind == "MISSION_ACK" and m.mission_type == mission_type:
                if m.type != MAV_MISSION_ACCEPTED:
                    raise FenceUploadError(f"the vehicle refused the fence: MAV_MISSION_RESULT {m.type}")
                return len(items)
            elif on_message is not None:
                on_message(m)
        time.sleep(0.01)
    raise FenceUploadError(f"no answer to the fence upload in {timeout_s:.0f} s")
