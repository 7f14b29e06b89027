"""The automatic tuning of the hysteresis k and of Eq. (12)'s A/B map over recorded sessions (the paper's
future work), with optuna.

A candidate is (``hysteresis_k``, ``a_max``, ``a_min``): k of Eq. (12) and the A of its bracket
(A = a_max at low predicted acceleration, a_min at high, B = 1 − A; ``robots/selection/decision_function.py``).
A trial replays every session with the candidate (:func:`server.replay.replay_session.replay`, simulated
time, deterministic) and scores it by :func:`session_cost`, summed over the sessions; optuna minimises it.

**Objective** (per session, summed): ``transfers + 5·aborted transfers + 20·holds by a late transfer + 2·time
held [s] + 100·(min clearance < safety_distance)``: the fewest transfers, and no transfer so late that the
holder had to stop with no arm able to continue, and no clearance below the margin, each far dearer than a
transfer saved.

Parallel over processes: each worker process loads the same optuna study from its RDB storage (a SQLite file
here, or any URL optuna takes, e.g. a PostgreSQL server shared by several machines, each running
``vrobot tune`` with the same ``--storage`` and ``--study``) and runs trials until the study has
``n_trials`` finished ones (``optuna.study.MaxTrialsCallback``): optuna's own distributed mode.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from server.recording.recording_reader import Recording, read_recording
from server.replay.replay_session import replay
from server.replay.session_summary import summarize

if TYPE_CHECKING:
    import optuna  # an optional dependency (the tune extra): imported where it runs

logger = logging.getLogger(__name__)

K_RANGE = (1.0, 3.0)
"""Search range of the hysteresis k (Eq. 12; ≥ 1)."""
A_MAX_RANGE = (0.5, 1.0)
"""Search range of a_max (A at low predicted acceleration)."""
A_MIN_SHARE_RANGE = (0.3, 1.0)
"""a_min is searched as a share of a_max (a_min ≤ a_max by the schema)."""


def session_cost(summary: dict[str, Any]) -> float:
    """The objective of one replayed session (module docstring); lower is better."""
    clearance = summary["min_clearance_m"]
    below = clearance is not None and clearance < summary["clearance_margin_m"]
    return (
        summary["transfers"]
        + 5.0 * summary["transfers_aborted"]
        + 20.0 * summary["late_transfer_holds"]
        + 2.0 * (summary["time_held_s"] or 0.0)
        + 100.0 * below
    )


@dataclass(frozen=True)
class Candidate:
    hysteresis_k: float
    a_max: float
    a_min: float

    def overrides(self) -> dict[str, Any]:
        return {"selection": {"hysteresis_k": self.hysteresis_k, "a_max": self.a_max, "a_min": self.a_min}}


def evaluate_candidate(
    candidate: Candidate, recordings: Sequence[Recording]
) -> tuple[float, list[dict[str, Any]]]:
    """(summed cost, each session's summary) of one candidate: one replay per session."""
    summaries = [summarize(replay(r, overrides=candidate.overrides())) for r in recordings]
    return sum(session_cost(s) for s in summaries), summaries


def _suggest(trial: optuna.Trial) -> Candidate:
    k = trial.suggest_float("hysteresis_k", *K_RANGE)
    a_max = trial.suggest_float("a_max", *A_MAX_RANGE)
    share = trial.suggest_float("a_min_share", *A_MIN_SHARE_RANGE)
    return Candidate(round(k, 4), round(a_max, 4), round(a_max * share, 4))


def run_worker(files: Sequence[str], storage: str, study_name: str, n_trials: int) -> None:
    """One worker process: trials of the shared study until it has ``n_trials`` finished ones."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    # every replay's guard refusals and holds are in its summary; the log would print thousands of them
    logging.getLogger().setLevel(max(logging.getLogger().level, logging.ERROR))
    recordings = [read_recording(f) for f in files]
    study = optuna.load_study(study_name=study_name, storage=storage)

    def objective(trial: optuna.Trial) -> float:
        candidate = _suggest(trial)
        trial.set_user_attr("a_min", candidate.a_min)
        cost, summaries = evaluate_candidate(candidate, recordings)
        trial.set_user_attr(
            "sessions",
            [
                {
                    "transfers": s["transfers"],
                    "aborted": s["transfers_aborted"],
                    "late_holds": s["late_transfer_holds"],
                    "time_held_s": s["time_held_s"],
                    "min_clearance_m": s["min_clearance_m"],
                }
                for s in summaries
            ],
        )
        return cost

    study.optimize(
        objective,
        callbacks=[optuna.study.MaxTrialsCallback(n_trials, states=(optuna.trial.TrialState.COMPLETE,))],
    )


def create_study(storage: str, study_name: str, *, seed: int, baseline: Candidate | None) -> optuna.Study:
    """The study (created, or loaded when it exists: another host started it); the cell's own values are
    enqueued as the first trial, so the table always shows the baseline."""
    import optuna

    study = optuna.create_study(
        study_name=study_name,
        storage=storage,
        direction="minimize",
        sampler=optuna.samplers.TPESampler(seed=seed),
        load_if_exists=True,
    )
    if baseline is not None and not study.trials:
        study.enqueue_trial(
            {
                "hysteresis_k": baseline.hysteresis_k,
                "a_max": baseline.a_max,
                "a_min_share": baseline.a_min / baseline.a_max if baseline.a_max > 0 else 1.0,
            }
        )
    return study


__all__ = ["Candidate", "create_study", "evaluate_candidate", "run_worker", "session_cost"]
