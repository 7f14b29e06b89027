"""PNG plots of an analysis (matplotlib, the ``analysis`` extra): the spectra, and the paper's Fig. 8 as a graph
(RJ, Φ, CR, Reval and Q per arm along the session, the transfers marked)."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

from server.analysis.session_analysis import SessionAnalysis
from server.analysis.spectral_analysis import POWER_FRACTION, Spectrum
from server.recording import channels
from server.recording.recording_reader import Recording
from server.replay.session_summary import transfers


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - the extra is part of dev
        raise RuntimeError("the plots need matplotlib: pip install 'virtual-robot[analysis]'") from e
    return plt


def plot_spectra(analysis: SessionAnalysis, path: str | Path, *, title: str) -> None:
    """The velocity power spectra (normalised), each signal's highest significant frequency marked."""
    plt = _pyplot()
    spectra: list[Spectrum] = [
        s
        for s in (
            analysis.operator_linear,
            analysis.operator_angular,
            analysis.object_linear,
            analysis.object_angular,
        )
        if s is not None
    ]
    spectra += list(analysis.joints.values())
    fig, axes = plt.subplots(len(spectra), 1, figsize=(9, 1.7 * len(spectra) + 0.8), sharex=True, squeeze=False)
    for ax, s in zip(axes[:, 0], spectra, strict=True):
        top = float(s.power.max()) or 1.0
        ax.plot(s.frequencies_hz, s.power / top, lw=0.9)
        if s.highest_frequency_hz is not None:
            ax.axvline(s.highest_frequency_hz, color="C3", ls="--", lw=1)
            ax.text(s.highest_frequency_hz, 0.9, f" {s.highest_frequency_hz:.2f} Hz", color="C3", va="top")
        ax.set_ylabel("power (norm.)")
        ax.set_title(f"{s.name} (RMS {s.rms_speed:.3g}/s)", fontsize=9)
        ax.set_xlim(0, 5)
    axes[-1, 0].set_xlabel("frequency [Hz]")
    period = analysis.selection_period_s
    fig.suptitle(
        f"{title}: highest significant frequency {analysis.highest_frequency_hz or 0:.2f} Hz "
        f"({100 * POWER_FRACTION:.0f} % of the velocity power below it) → T_s = {period or float('nan'):.3f} s",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_timeline(recording: Recording, path: str | Path, *, title: str) -> None:
    """RJ, Φ, CR, Reval and Q per arm along the session; each transfer's switch marked (Fig. 8 as a graph)."""
    plt = _pyplot()
    results = recording.topic(channels.SELECTION_RESULT)
    robots = sorted({rid for r in results for rid in r["robots"]})
    keys = ("RJ", "Phi", "CR", "Reval", "Q")
    fig, axes = plt.subplots(len(keys), 1, figsize=(9, 8), sharex=True)
    for ax, key in zip(axes, keys, strict=True):
        for i, rid in enumerate(robots):
            t = [r["time_s"] for r in results if rid in r["robots"]]
            v = [
                r["robots"][rid][key] if r["robots"][rid][key] is not None else float("nan")
                for r in results
                if rid in r["robots"]
            ]
            ax.plot(t, v, lw=1, color=f"C{i}", label=rid)
        ax.set_ylabel(key)
        for tr in transfers(recording):
            if tr["switch_s"] is not None:
                ax.axvline(tr["switch_s"], color="0.5", ls=":", lw=1)
    axes[0].legend(loc="upper right", fontsize=8)
    sel = [(r["time_s"], r["selected"]) for r in results]
    for ax in axes:
        for (t0, who), (t1, _) in itertools.pairwise(sel):
            if who is None:
                ax.axvspan(t0, t1, color="C3", alpha=0.08, lw=0)
    axes[-1].set_xlabel("time [s]   (dotted: a transfer's switch of the active arm; red: no robot selected)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


__all__ = ["plot_spectra", "plot_timeline"]
