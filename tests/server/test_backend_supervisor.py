"""BackendSupervisor.step on simulated time: no service, no backends, no clock to patch."""

from __future__ import annotations

from server.runtime.backend_supervisor import BackendReport, BackendSupervisor

STALE = 0.1


def _report(t_fb: float | None, **kw: object) -> BackendReport:
    args: dict[str, object] = {"connected": True, "faulted": False, "reason": None, "supervises_feedback": False}
    args.update(kw)
    return BackendReport(feedback_time_s=t_fb, **args)  # type: ignore[arg-type]


def test_a_silent_stream_faults_after_two_awake_checks_and_clears_on_fresh_feedback() -> None:
    sup = BackendSupervisor(stale_s=STALE, started_at_s=0.0)
    assert sup.step(0.0, {"R1": _report(0.0)}).faulted == ()
    assert sup.step(0.018, {"R1": _report(0.018)}).faulted == ()
    t = 0.018
    steps = []
    while t < 0.3:  # the stream stops at 0.018 s; the checks go on every 18 ms
        t += 0.018
        steps.append(sup.step(t, {"R1": _report(0.018)}))
    faulted = [e for s in steps for e in s.faulted]
    assert len(faulted) == 1
    assert faulted[0].reason.startswith("no feedback")
    assert faulted[0].time_s > 0.018 + STALE
    assert "R1" in sup.faults
    cleared = sup.step(t + 0.018, {"R1": _report(t + 0.018)}).cleared
    assert [e.robot_id for e in cleared] == ["R1"]
    assert sup.faults == {}
    assert [e.cleared for e in sup.log_of("R1")] == [False, True]


def test_a_stall_of_the_process_itself_is_not_a_silence() -> None:
    """After a 0.5 s stall the catch-up ticks come back to back, before any reader ran: not stale."""
    sup = BackendSupervisor(stale_s=STALE, started_at_s=0.0)
    sup.step(0.0, {"R1": _report(0.0)})
    sup.step(0.018, {"R1": _report(0.018)})
    late = sup.step(0.518, {"R1": _report(0.018)})
    catch_up = sup.step(0.519, {"R1": _report(0.018)}, readers_had_turn=False)
    assert late.faulted == ()
    assert catch_up.faulted == ()
    assert sup.step(0.536, {"R1": _report(0.53)}).faulted == ()


def test_a_lost_link_faults_at_once_and_a_new_reason_is_logged() -> None:
    sup = BackendSupervisor(stale_s=STALE, started_at_s=0.0)
    step = sup.step(0.0, {"R1": _report(0.0, connected=False, reason="state port closed")})
    assert [e.reason for e in step.faulted] == ["disconnected: state port closed"]
    step = sup.step(0.018, {"R1": _report(0.0, faulted=True, reason="e-stop")})
    assert [e.reason for e in step.changed] == ["faulted: e-stop"]
    assert len(list(sup.log_of("R1"))) == 2


def test_a_following_error_is_latched_until_cleared() -> None:
    sup = BackendSupervisor(stale_s=STALE, started_at_s=0.0)
    assert sup.step(0.0, {"R1": _report(0.0, following_error="following error: joint 3")}).faulted
    assert not sup.fault("R1", "following error: joint 3", 0.01)  # already faulted: not new
    sup.clear("R1", 0.02)
    assert sup.faults == {}
