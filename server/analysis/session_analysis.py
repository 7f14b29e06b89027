"""``analyze``: §V from a session recording (:mod:`server.analysis.spectral_analysis` has the criterion).

The signals: the operator's trajectory (``operator/target``: linear and angular velocity; it sets the
period), the object's (``operator/object``) and each arm's measured joints (``joint/<robot>/measured``),
reported beside it; all resampled on the communication period recorded in the file's cell.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from robots.geometry.se3 import quat_conjugate, quat_log, quat_multiply, quat_normalize
from server.analysis.spectral_analysis import (
    STILL_ANGULAR_RADPS,
    STILL_LINEAR_MPS,
    Spectrum,
    selection_period,
    spectrum_of_velocity,
    uniform_resample,
    velocity_spectrum,
)
from server.recording import channels
from server.recording.recording_reader import Recording


@dataclass(frozen=True)
class SessionAnalysis:
    """The spectra of one recording and what they imply."""

    operator_linear: Spectrum | None
    operator_angular: Spectrum | None
    object_linear: Spectrum | None
    object_angular: Spectrum | None
    joints: dict[str, Spectrum]
    """robot id → its six joints' spectrum (reported, not used for the period: see the criterion)."""
    comm_period_s: float
    highest_frequency_hz: float | None
    selection_period_s: float | None
    recorded_selection_period_s: float

    def as_json(self) -> dict[str, Any]:
        def f(s: Spectrum | None) -> dict[str, Any] | None:
            if s is None:
                return None
            return {"highest_frequency_hz": _r(s.highest_frequency_hz), "rms_speed": _r(s.rms_speed)}

        return {
            "highest_frequency_hz": _r(self.highest_frequency_hz),
            "selection_period_s": _r(self.selection_period_s),
            "comm_period_s": self.comm_period_s,
            "recorded_selection_period_s": self.recorded_selection_period_s,
            "operator_linear": f(self.operator_linear),
            "operator_angular": f(self.operator_angular),
            "object_linear": f(self.object_linear),
            "object_angular": f(self.object_angular),
            "joints": {rid: f(s) for rid, s in self.joints.items()},
        }


def _r(x: float | None) -> float | None:
    return None if x is None else round(float(x), 4)


def _angular_velocity(times_s: np.ndarray, quats_wxyz: np.ndarray, dt_s: float) -> np.ndarray:
    """World-frame angular velocity (n-1, 3) [rad/s] from unit quaternions (n, 4), resampled every dt_s."""
    q = np.asarray(quats_wxyz, dtype=np.float64)
    for k in range(1, len(q)):  # one hemisphere: q and −q are the same rotation, interpolation needs one
        if float(np.dot(q[k], q[k - 1])) < 0.0:
            q[k] = -q[k]
    _, qs = uniform_resample(times_s, q, dt_s)
    qs = quat_normalize(qs)
    dq = quat_multiply(qs[1:], quat_conjugate(qs[:-1]))  # q_{k+1} = dq · q_k
    return np.asarray(quat_log(dq), dtype=np.float64) / dt_s


def _pose_spectra(msgs: list[dict[str, Any]], what: str, dt: float) -> tuple[Spectrum | None, Spectrum | None]:
    """(linear, angular) velocity spectra of a ``PoseInFrame`` topic (None when too short)."""
    if len(msgs) < 8:
        return None, None
    t = np.array([m["time_s"] for m in msgs])
    p = np.array([[m["pose"]["position"][k] for k in "xyz"] for m in msgs])
    o = np.array([[m["pose"]["orientation"][k] for k in "wxyz"] for m in msgs])
    linear = velocity_spectrum(f"{what} linear velocity", t, p, dt, still=STILL_LINEAR_MPS)
    angular = spectrum_of_velocity(
        f"{what} angular velocity", _angular_velocity(t, o, dt), dt, still=STILL_ANGULAR_RADPS
    )
    return linear, angular


def _operator_poses(recording: Recording) -> list[dict[str, Any]]:
    """The pose stream the operator sent (``operator/input`` pose messages, accepted or not), as ``PoseInFrame``
    dicts: what the operator asked for, before the service saturated or slowed it down."""
    out: list[dict[str, Any]] = []
    for m in recording.topic(channels.OPERATOR_INPUT):
        try:
            msg = json.loads(m.get("text", ""))
        except (TypeError, ValueError):
            continue
        if not isinstance(msg, dict) or msg.get("type") != "pose":
            continue
        p, q = msg.get("position"), msg.get("orientation")
        if not (isinstance(p, list) and isinstance(q, list) and len(p) == 3 and len(q) == 4):
            continue
        out.append(
            {
                "time_s": m["time_s"],
                "pose": {
                    "position": dict(zip("xyz", p, strict=True)),
                    "orientation": dict(zip("wxyz", q, strict=True)),
                },
            }
        )
    return out


def analyze(recording: Recording) -> SessionAnalysis:
    """The spectra and the selection period they imply (see the module and the criterion).

    The operator's spectra are of the pose stream it sent when it sent one (a script, a pose-streaming client):
    the target the service followed is that stream saturated at the speed caps and slowed down by the chain
    look-ahead, which adds frequencies the operator never asked for. Twist input (a SpaceMouse, the console):
    the target."""
    timing = recording.session["cell"]["method"]["timing"]
    dt = float(timing["comm_period_s"])
    sent = _operator_poses(recording)
    op_source = sent if len(sent) >= 8 else recording.topic(channels.OPERATOR_TARGET)
    op_linear, op_angular = _pose_spectra(op_source, "operator", dt)
    linear, angular = _pose_spectra(recording.topic(channels.OPERATOR_OBJECT), "object", dt)
    joints: dict[str, Spectrum] = {}
    for topic in sorted(recording.messages):
        if topic.startswith("joint/") and topic.endswith("/measured"):
            msgs = recording.topic(topic)
            if len(msgs) >= 8:
                rid = topic.split("/")[1]
                t = np.array([m["time_s"] for m in msgs])
                q = np.array([m["q"] for m in msgs])
                joints[rid] = velocity_spectrum(f"{rid} joints", t, q, dt)
    found = [s.highest_frequency_hz for s in (op_linear, op_angular) if s is not None and s.highest_frequency_hz]
    f_max = max(found) if found else None
    return SessionAnalysis(
        operator_linear=op_linear,
        operator_angular=op_angular,
        object_linear=linear,
        object_angular=angular,
        joints=joints,
        comm_period_s=dt,
        highest_frequency_hz=f_max,
        selection_period_s=selection_period(f_max, dt) if f_max else None,
        recorded_selection_period_s=float(timing["selection_period_s"]),
    )


__all__ = ["SessionAnalysis", "analyze"]
