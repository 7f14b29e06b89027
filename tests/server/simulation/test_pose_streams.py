"""A pose stream faster than the arms can follow, against the service on simulated time (issue 11, item 6).

An operator spins the cube about z with absolute poses at the 18 ms rate, 15 °/s rising to 30 °/s for 24 s
(540°): the pair follows a few tens of degrees today. Before item 6 the target ran up to 180° ahead of the
object and a stream whose target had stopped was refused as a jump for good."""

from __future__ import annotations

import json
import math
from collections import Counter

from config.loader import load_cell
from robots.geometry.se3 import pose_error, pose_matrix
from server.simulation.simulated_session import SimulatedSession


def test_a_spin_faster_than_the_arms_saturates_and_is_never_a_jump() -> None:
    cell = load_cell("inspection")
    with SimulatedSession(cell) as session:
        svc = session.service
        p0 = session.state()["object"]["position"]
        codes: Counter[str] = Counter()
        angle, duration_s, dt = 0.0, 24.0, session.comm_period_s
        worst_lead_rad = worst_lead_m = 0.0
        for k in range(round(duration_s / dt)):
            angle += math.radians(15.0 + 15.0 * k * dt / duration_s) * dt
            pose = {
                "type": "pose",
                "position": p0,
                "orientation": [math.cos(angle / 2), 0, 0, math.sin(angle / 2)],
            }
            for reply in session.send(json.dumps(pose)):
                codes[reply["code"]] += 1
            session.step()
            lead_m, lead_rad = pose_error(svc.target.T_world_target, svc.T_world_object)
            worst_lead_m, worst_lead_rad = max(worst_lead_m, float(lead_m)), max(worst_lead_rad, float(lead_rad))
        assert math.degrees(angle) > 539.0
        # a continuous stream is never a jump; the only refusals are poses no free grasp of any arm reaches
        assert set(codes) <= {"unreachable"}, codes
        # the target waits for the arms: at most the lead bound (+ one step) ahead of the object, every tick
        step_rad = cell.server.max_angular_speed * 2 * dt
        assert worst_lead_rad <= cell.server.max_lead_rad + step_rad
        assert worst_lead_m <= cell.server.max_lead_m
        # the stream goes on: it turns back at 30 °/s to where the object is and stays there; as soon as its
        # poses are within reach again they are accepted (measured from the stream, 100°+ from the target),
        # and the target ends on the stream's last pose
        o = session.state()["object"]["orientation"]
        yaw_object = 2.0 * math.atan2(o[3], o[0])
        yaw_end = yaw_object + 2.0 * math.pi * round((angle - yaw_object) / (2.0 * math.pi))
        back_codes = []
        n_back = math.ceil(abs(angle - yaw_end) / (math.radians(30.0) * dt))
        for k in range(n_back + round(2.0 / dt)):
            a = angle + (yaw_end - angle) * min(1.0, (k + 1) / n_back)
            pose = {"type": "pose", "position": p0, "orientation": [math.cos(a / 2), 0, 0, math.sin(a / 2)]}
            back_codes.append([r["code"] for r in session.send(json.dumps(pose))])
            session.step()
        assert all(c in ([], ["unreachable"]) for c in back_codes)
        assert back_codes[-round(2.5 / dt) :] == [[]] * round(2.5 / dt)
        q_end = [math.cos(yaw_end / 2), 0, 0, math.sin(yaw_end / 2)]
        assert float(pose_error(svc.target.T_world_target, pose_matrix(p0, q_end))[1]) < 1e-9
