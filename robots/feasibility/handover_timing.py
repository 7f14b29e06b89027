"""How long a handover takes, phase by phase, from the cell's parameters and the handover code's speeds.

The phases of :mod:`robots.planning.handover` (the joint leg to the pre-grasp is left out: the oracle assumes
the incoming arm waits at its pre-grasp, as an idle arm near it does):

- approach: the Cartesian leg along the face normal at ``approach_speed``, its last ``contact_distance`` at
  ``contact_speed`` (:class:`robots.planning.handover.HandoverMotion`, the controller's own numbers);
- grasp: the incoming gripper closes, ``gripper.close_time_s``;
- both hold: ``planning.both_hold_s`` (default two communication periods);
- release: the outgoing gripper opens, ``gripper.open_time_s``;
- retreat: the outgoing arm backs off along its normal to ``retreat_clearance`` at ``approach_speed``; coupled
  to the moving object (``retreat_coupled``, as the handover code does it: the outgoing arm must follow the object,
  jaws open, until it is off) or not (it backs off on its own once its jaws are open: only the release itself
  needs the object where the arm can open its jaws).
"""

from __future__ import annotations

from dataclasses import dataclass

from config.schema import CellConfig
from robots.planning.handover import HandoverMotion


@dataclass(frozen=True)
class HandoverTiming:
    """Phase durations of one handover [s]."""

    approach_s: float
    """Incoming arm: pre-grasp → grasp along the face normal (its jaws open)."""
    grasp_s: float
    """Incoming gripper closing (jaws open → closed, still at the grasp)."""
    both_hold_s: float
    """Both arms hold the object."""
    release_s: float
    """Outgoing gripper opening (its jaws open at the grasp)."""
    retreat_s: float
    """Outgoing arm: grasp → pre-grasp along its face normal (its jaws open)."""
    retreat_coupled: bool = True
    """The retreat follows the moving object (the outgoing arm must be able to release all along it)."""

    def __post_init__(self) -> None:
        for name in ("approach_s", "grasp_s", "both_hold_s", "release_s", "retreat_s"):
            v = getattr(self, name)
            if not v >= 0.0:
                raise ValueError(f"{name} must be ≥ 0 [s], got {v}")

    @classmethod
    def from_cell(cls, cell: CellConfig, *, retreat_coupled: bool = True) -> HandoverTiming:
        """The durations the service's handover takes in ``cell`` (see the module doc)."""
        motion = HandoverMotion.of_cell(cell)
        return cls(
            approach_s=motion.approach_leg_s,
            grasp_s=cell.gripper.close_time_s,
            both_hold_s=motion.both_hold_s,
            release_s=cell.gripper.open_time_s,
            retreat_s=motion.retreat_leg_s,
            retreat_coupled=retreat_coupled,
        )

    @property
    def total_s(self) -> float:
        """Approach start → retreat end [s]."""
        return self.approach_s + self.grasp_s + self.both_hold_s + self.release_s + self.retreat_s

    @property
    def incoming_open_s(self) -> float:
        """How long the incoming arm is at or near the object with its jaws open (approach + grasp) [s]."""
        return self.approach_s + self.grasp_s

    @property
    def outgoing_open_s(self) -> float:
        """How long the outgoing arm must follow the object with its jaws open: release, and the retreat when
        it is coupled [s]."""
        return self.release_s + (self.retreat_s if self.retreat_coupled else 0.0)
