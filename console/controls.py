"""Operator controls in the console's side panel, one set per browser tab (viser client).

Hold is always enabled: an emergency stop never asks for a password. Everything else (resume, the gizmo on
the object target, hysteresis k, the A/B map of Eq. 12, the demos) stays disabled in a tab until the
operator token is entered there. Status (backends, operator, clients, transfer phase, hold reason) and
warnings are shown to everyone. Every command goes through :meth:`ServiceView.submit`; a refusal is shown
under "Last command" and changes nothing.
"""

from __future__ import annotations

import concurrent.futures
import logging
import secrets
from collections.abc import Mapping
from typing import Any, Protocol

import viser

from console.service_view import (
    ConsoleCommand,
    ConsoleCommandError,
    DemoRequest,
    SelectionParametersRequest,
    ServiceView,
)
from server.teleop.messages import HoldCommand, PoseCommand, ResumeCommand

logger = logging.getLogger(__name__)

REPLY_TIMEOUT_S = 2.0
"""How long a control waits for the service to apply a command [s]."""


def operator_speed_text(state: Mapping[str, Any]) -> str:
    """The operator-speed line: 1.0 (or absent) is full speed, less is the Virtual Robot slowing the operator."""
    scale = float(state.get("operator_speed_scale") or 1.0)
    return "**operator speed:** full" if scale >= 1.0 else f"**operator speed: slowed to {100 * scale:.0f} %**"


def status_markdown(state: Mapping[str, Any] | None, view: ServiceView) -> str:
    """The status panel's text: active arm, transfer phase, hold reason, backends and connections."""
    st = view.status()
    lines = []
    if state is None:
        lines.append("**waiting for the first cycle**")
    else:
        transfer = state.get("transfer") or {}
        phase = transfer.get("phase", "none")
        lines.append(f"**active:** {state.get('active') or '—'} · cycle {state.get('cycle')}")
        if phase != "none":
            lines.append(f"**transfer:** {phase} ({transfer.get('from')} → {transfer.get('to')})")
        else:
            lines.append("**transfer:** none")
        lines.append(f"**HELD:** {state.get('reason')}" if state.get("held") else "**running**")
        lines.append(operator_speed_text(state))
        for r in state.get("robots", ()):
            if r.get("reason"):
                lines.append(f"- {r['id']}: {r['reason']}")
    for b in st.backends:
        health = "faulted" if b.faulted else ("connected" if b.connected else "disconnected")
        lines.append(f"- {b.robot_id} ({b.kind}): {health}{f' — {b.reason}' if b.reason else ''}")
    lines.append(f"operator: {'connected' if st.operator_connected else 'none'} · clients: {st.clients}")
    lines.append(f"recording: {st.recording}")
    return "  \n".join(lines)


def warnings_markdown(view: ServiceView) -> str:
    w = view.status().warnings
    return "  \n".join(f"⚠ {x}" for x in w) if w else "no warnings"


class _Lockable(Protocol):
    """A control the token unlocks (every viser input handle)."""

    disabled: bool


class OperatorControls:
    """The side panel of one client; see the module docstring."""

    def __init__(self, client: viser.ClientHandle, view: ServiceView, *, token: str) -> None:
        self._client = client
        self._view = view
        self._token = token
        gui = client.gui
        sel = view.cell.method.selection
        with gui.add_folder("Operator"):
            self.hold_button = gui.add_button("Hold", color="red")
            self.token_input = gui.add_text("Token", initial_value="")
            self.unlock_button = gui.add_button("Unlock controls")
            self.resume_button = gui.add_button("Resume", color="green", disabled=True)
            self.gizmo_checkbox = gui.add_checkbox("Drag target (gizmo)", initial_value=False, disabled=True)
            self.k_slider = gui.add_slider(
                "Hysteresis k", min=1.0, max=3.0, step=0.05, initial_value=sel.hysteresis_k, disabled=True
            )
            self.accel_low = gui.add_number("A/B: accel low [m/s²]", sel.accel_low, step=0.05, disabled=True)
            self.accel_high = gui.add_number("A/B: accel high [m/s²]", sel.accel_high, step=0.05, disabled=True)
            self.a_max = gui.add_number("A/B: a_max", sel.a_max, min=0.0, max=1.0, step=0.05, disabled=True)
            self.a_min = gui.add_number("A/B: a_min", sel.a_min, min=0.0, max=1.0, step=0.05, disabled=True)
            self.ab_button = gui.add_button("Apply A/B map", disabled=True)
            demos = view.demo_names
            self.demo_dropdown = gui.add_dropdown("Demo", options=demos or ("(none offered)",), disabled=True)
            self.demo_start = gui.add_button("Start demo", disabled=True)
            self.demo_stop = gui.add_button("Stop demo", disabled=True)
            self.last_reply = gui.add_markdown("")
        with gui.add_folder("Status"):
            self.status = gui.add_markdown("")
            self.warnings = gui.add_markdown("")
        self._locked: list[_Lockable] = [
            self.resume_button,
            self.gizmo_checkbox,
            self.k_slider,
            self.accel_low,
            self.accel_high,
            self.a_max,
            self.a_min,
            self.ab_button,
        ]
        if demos:
            self._locked += [self.demo_dropdown, self.demo_start, self.demo_stop]
        self.unlocked = False
        self.gizmo: viser.TransformControlsHandle | None = None
        self._dragging = False
        self._wire()

    # ------------------------------------------------------------------------------------------------

    def _send(self, command: ConsoleCommand) -> bool:
        future = self._view.submit(command)
        try:
            future.result(timeout=REPLY_TIMEOUT_S)
        except ConsoleCommandError as e:
            self.last_reply.content = f"**refused:** {e}"
            return False
        except concurrent.futures.TimeoutError:
            self.last_reply.content = "**no reply from the service**"
            return False
        self.last_reply.content = f"ok: {type(command).__name__}"
        return True

    def _wire(self) -> None:
        @self.hold_button.on_click
        def _(_: viser.GuiEvent) -> None:
            self._send(HoldCommand(type="hold"))

        @self.unlock_button.on_click
        def _(_: viser.GuiEvent) -> None:
            ok = secrets.compare_digest(self.token_input.value.encode(), self._token.encode())
            self.unlock(ok)

        @self.resume_button.on_click
        def _(_: viser.GuiEvent) -> None:
            self._send(ResumeCommand(type="resume"))

        @self.k_slider.on_update
        def _(_: viser.GuiEvent) -> None:
            if self.unlocked:
                self._send(SelectionParametersRequest(hysteresis_k=float(self.k_slider.value)))

        @self.ab_button.on_click
        def _(_: viser.GuiEvent) -> None:
            self._send(
                SelectionParametersRequest(
                    accel_low=float(self.accel_low.value),
                    accel_high=float(self.accel_high.value),
                    a_min=float(self.a_min.value),
                    a_max=float(self.a_max.value),
                )
            )

        @self.demo_start.on_click
        def _(_: viser.GuiEvent) -> None:
            self._send(DemoRequest(str(self.demo_dropdown.value)))

        @self.demo_stop.on_click
        def _(_: viser.GuiEvent) -> None:
            self._send(DemoRequest(None))

        @self.gizmo_checkbox.on_update
        def _(_: viser.GuiEvent) -> None:
            self._set_gizmo(bool(self.gizmo_checkbox.value))

    def unlock(self, ok: bool) -> None:
        if not ok:
            self.last_reply.content = "**wrong token**"
            return
        self.unlocked = True
        for h in self._locked:
            h.disabled = False
        self.last_reply.content = "controls unlocked"

    def _set_gizmo(self, on: bool) -> None:
        if not on:
            if self.gizmo is not None:
                self.gizmo.remove()
                self.gizmo = None
            return
        if not self.unlocked or self.gizmo is not None:
            return
        state = self._view.latest_state()
        target = (state or {}).get("target") or {}
        gizmo = self._client.scene.add_transform_controls(
            "/target_gizmo",
            scale=0.2,
            position=tuple(target.get("position", self._view.cell.object.initial_pose.position)),
            wxyz=tuple(target.get("orientation", self._view.cell.object.initial_pose.orientation)),
        )

        @gizmo.on_update
        def _(event: viser.TransformControlsEvent) -> None:
            self._dragging = event.phase != "end" if hasattr(event, "phase") else True
            p = tuple(float(x) for x in gizmo.position)
            q = tuple(float(x) for x in gizmo.wxyz)
            self._send(PoseCommand(type="pose", position=(p[0], p[1], p[2]), orientation=(q[0], q[1], q[2], q[3])))

        self.gizmo = gizmo

    def refresh(self, state: Mapping[str, Any] | None) -> None:
        """Per-cycle update: status text, and the gizmo follows the target while not dragged."""
        self.status.content = status_markdown(state, self._view)
        self.warnings.content = warnings_markdown(self._view)
        if self.gizmo is not None and not self._dragging and state is not None and state.get("target"):
            self.gizmo.position = tuple(state["target"]["position"])
            self.gizmo.wxyz = tuple(state["target"]["orientation"])
