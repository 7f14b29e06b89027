"""``summarize``: what an integrator asks of a session, from its recording (a live run's or a replay's).

Computed from the recorded messages only, so a live run and its replay are summarised by the same code:

- transfers: each handover that started (its ``approach`` phase), the cycle its approach started, the cycle the
  active arm changed (``switch_cycle``; None: aborted) and the cycle it ended;
- holds: each interval the Virtual Robot held (latched, or the core holding the object still), its reason and
  duration; ``late_transfer_holds``: those whose reason is the core's "no robot can continue safely" (the
  holder had to stop before another arm could take over: the hysteresis kept it too long);
- time held [s]; operator slowdown (the share of time the operator's target was slowed, and the mean scale);
- min clearance: the smallest link distance any arm's evaluation reported to an obstacle or the camera's line
  of sight [m], and the margin (``safety_distance``); the smallest arm–arm distance separately (two grippers
  on the shared cube in a handover keep their own, smaller margin);
- min Av (Eq. 9) of the arm selected; time active per arm [s];
- object tracking error: object vs operator target while not held [m] (median, p95, max).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from server.recording import channels
from server.recording.recording_reader import Recording

LATE_TRANSFER_REASON = "no robot can continue safely"
"""The core's hold reason when no arm can continue (robots/selection/evaluator.py)."""


def _position(msg: dict[str, Any]) -> np.ndarray:
    p = msg["pose"]["position"]
    return np.array([p["x"], p["y"], p["z"]])


def transfers(recording: Recording) -> list[dict[str, Any]]:
    """Every handover started, from ``event/transfer`` (see module)."""
    out: list[dict[str, Any]] = []
    current: dict[str, Any] | None = None
    active: str | None = None
    for ev in recording.topic(channels.EVENT_TRANSFER):
        if current is None and ev["phase"] != "none":
            current = {
                "from": ev["from"],
                "to": ev["to"],
                "start_cycle": ev["cycle"],
                "start_s": round(ev["time_s"], 3),
                "switch_cycle": None,
                "switch_s": None,
                "end_cycle": None,
            }
        if (
            current is not None
            and active is not None
            and ev["active"] != active
            and current["switch_cycle"] is None
        ):
            current["switch_cycle"] = ev["cycle"]
            current["switch_s"] = round(ev["time_s"], 3)
        if current is not None and ev["phase"] == "none":
            current["end_cycle"] = ev["cycle"]
            current["completed"] = current["switch_cycle"] is not None
            out.append(current)
            current = None
        active = ev["active"]
    if current is not None:
        current["completed"] = current["switch_cycle"] is not None
        out.append(current)
    return out


def holds(recording: Recording, end_s: float) -> list[dict[str, Any]]:
    """Every hold interval with its reason and duration [s] (from ``event/hold``)."""
    out: list[dict[str, Any]] = []
    current: dict[str, Any] | None = None
    for ev in recording.topic(channels.EVENT_HOLD):
        if current is not None and (not ev["held"] or ev["reason"] != current["reason"]):
            current["duration_s"] = round(ev["time_s"] - current["start_s"], 3)
            out.append(current)
            current = None
        if ev["held"] and current is None:
            current = {"start_s": round(ev["time_s"], 3), "reason": ev["reason"], "latched": ev["latched"]}
    if current is not None:
        current["duration_s"] = round(end_s - current["start_s"], 3)
        out.append(current)
    return out


def _rounded(x: float | None, digits: int = 4) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), digits)


def summarize(recording: Recording) -> dict[str, Any]:
    """The session's summary (see module); every float rounded so that equal runs print equal JSON."""
    cell = recording.session["cell"]
    margin = float(cell["method"]["collision"]["safety_distance"])
    states = recording.topic(channels.SELECTION_STATE)
    end_s = max((s["time_s"] for s in states), default=recording.duration_s)
    hold_list = holds(recording, end_s)
    # the operator's own hold and the end of the session (operator gone) are not the product's holds
    product_holds = [h for h in hold_list if not (h["latched"] and _operator_reason(h["reason"]))]
    late = [h for h in hold_list if (h["reason"] or "").startswith(LATE_TRANSFER_REASON)]
    results = recording.topic(channels.SELECTION_RESULT)
    robot_ids = {rid for r in results for rid in r["robots"]}
    clearance = [
        ev["min_distance_m"]
        for r in results
        for ev in r["robots"].values()
        if ev.get("min_distance_m") is not None and ev.get("nearest_obstacle") not in robot_ids
    ]
    arm_arm = [
        ev["min_distance_m"]
        for r in results
        for ev in r["robots"].values()
        if ev.get("min_distance_m") is not None and ev.get("nearest_obstacle") in robot_ids
    ]
    av_selected = [
        r["robots"][r["selected"]]["Av"]
        for r in results
        if r["selected"] in r["robots"] and r["robots"][r["selected"]]["Av"] is not None
    ]
    period = float(cell["method"]["timing"]["selection_period_s"])
    active_s: dict[str, float] = {}
    scales = []
    for s in states:
        if s["state"].get("active") is not None and not s["state"]["held"]:
            active_s[s["state"]["active"]] = active_s.get(s["state"]["active"], 0.0) + period
        scales.append(float(s["state"].get("operator_speed_scale", 1.0) or 1.0))
    targets = recording.topic(channels.OPERATOR_TARGET)
    objects = recording.topic(channels.OPERATOR_OBJECT)
    held_at = _held_intervals(hold_list)
    errors = [
        float(np.linalg.norm(_position(o) - _position(t)))
        for t, o in zip(targets, objects, strict=False)
        if not any(a <= o["time_s"] < b for a, b in held_at)
    ]
    tr = transfers(recording)
    return {
        "duration_s": _rounded(end_s, 2),
        "cycles": len(states),
        "transfers": sum(1 for t in tr if t["completed"]),
        "transfers_aborted": sum(1 for t in tr if not t["completed"]),
        "transfer_list": tr,
        "holds": product_holds,
        "late_transfer_holds": len(late),
        "time_held_s": _rounded(sum(h["duration_s"] for h in product_holds), 3),
        "operator_slowdown": {
            "slowed_share": _rounded(float(np.mean([x < 1.0 for x in scales])) if scales else 0.0, 4),
            "mean_scale": _rounded(float(np.mean(scales)) if scales else 1.0, 4),
        },
        "min_clearance_m": _rounded(min(clearance, default=math.inf), 5),
        "clearance_margin_m": margin,
        "min_arm_arm_m": _rounded(min(arm_arm, default=math.inf), 5),
        "min_av_selected": _rounded(min(av_selected, default=math.inf), 4),
        "time_active_s": {rid: _rounded(t, 3) for rid, t in sorted(active_s.items())},
        "tracking_error_mm": {
            "median": _rounded(1000 * float(np.median(errors)), 3) if errors else None,
            "p95": _rounded(1000 * float(np.percentile(errors, 95)), 3) if errors else None,
            "max": _rounded(1000 * max(errors), 3) if errors else None,
        },
    }


def _operator_reason(reason: str | None) -> bool:
    """A hold the operator asked for or caused by leaving (a demo's end included)."""
    r = reason or ""
    return r in ("operator hold", "hold requested over REST", "operator disconnected") or r.startswith("demo ")


def _held_intervals(hold_list: list[dict[str, Any]]) -> list[tuple[float, float]]:
    return [(h["start_s"], h["start_s"] + h["duration_s"]) for h in hold_list]


__all__ = ["holds", "summarize", "transfers"]
