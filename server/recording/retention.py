"""Size and age caps of the recordings directory: the oldest files go first."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class RecordingLimits:
    """Caps of one run's files and of the directory."""

    max_file_bytes: int = 256 * 1024 * 1024
    """A file reaching this size is finished and the run continues in the next part [bytes]."""
    keep_bytes: int = 4 * 1024 * 1024 * 1024
    """All recordings in the directory together; beyond it the oldest are deleted [bytes]."""
    keep_age_s: float = 30 * 24 * 3600.0
    """Recordings older than this are deleted [s]."""


def recordings_in(directory: Path) -> list[Path]:
    """The ``*.mcap`` files of ``directory``, oldest first (modification time)."""
    try:
        files = [p for p in directory.iterdir() if p.suffix == ".mcap" and p.is_file()]
    except OSError:
        return []
    return sorted(files, key=lambda p: (p.stat().st_mtime, p.name))


def enforce_retention(directory: Path, limits: RecordingLimits, *, keep: Iterable[Path] = ()) -> list[Path]:
    """Delete the oldest recordings beyond ``limits`` (never those in ``keep``); return what was deleted."""
    keep_set = {p.resolve() for p in keep}
    now = time.time()
    files = [p for p in recordings_in(directory) if p.resolve() not in keep_set]
    kept_bytes = sum(p.stat().st_size for p in keep_set if p.exists())
    deleted: list[Path] = []
    sizes = {p: p.stat().st_size for p in files}
    total = kept_bytes + sum(sizes.values())
    for p in files:  # oldest first
        too_old = now - p.stat().st_mtime > limits.keep_age_s
        if too_old or total > limits.keep_bytes:
            try:
                p.unlink()
            except OSError as e:
                logger.warning("cannot delete old recording %s: %s", p, e)
                continue
            total -= sizes[p]
            deleted.append(p)
            logger.info("deleted old recording %s (%s)", p.name, "age" if too_old else "size cap")
    return deleted
