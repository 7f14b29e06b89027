"""The predicted object trajectory (§III-A) with its uncertainty: a polyline through the k+1 predicted
positions and, at each point, an axis-aligned ellipsoid of ``coverage_sigmas``·d_i (the position part of
the learnt deviation), the region the dexterity samples Ω(p_i, d_i) cover (Eqs. 5–8)."""

from __future__ import annotations

import numpy as np
import viser

from robots.selection.selection_result import PredictedTrajectory

MAX_POINTS = 21
"""Horizon k ≤ 20 (PredictionConfig) plus the current point."""


class PredictionLayer:
    def __init__(self, scene: viser.SceneApi, *, coverage_sigmas: float) -> None:
        self.coverage_sigmas = coverage_sigmas
        self._line = scene.add_line_segments(
            "/prediction/path",
            points=np.zeros((1, 2, 3), dtype=np.float32),
            colors=(40, 200, 240),
            thickness=3.0,
            thickness_units="screen",
            visible=False,
        )
        self._scene = scene
        self._spheres = [
            scene.add_icosphere(
                f"/prediction/spread_{i:02d}",
                radius=1.0,
                color=(40, 200, 240),
                subdivisions=2,
                opacity=0.15,
                visible=False,
                cast_shadow=False,
                receive_shadow=False,
            )
            for i in range(MAX_POINTS)
        ]

    def update(self, prediction: PredictedTrajectory | None) -> None:
        if prediction is None or len(prediction.positions) < 2:
            self._line.visible = False
            for s in self._spheres:
                s.visible = False
            return
        p = np.asarray(prediction.positions, dtype=np.float64)[:MAX_POINTS]
        std = np.asarray(prediction.std, dtype=np.float64)[:MAX_POINTS, :3]
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(std))):
            return
        self._line.points = np.stack([p[:-1], p[1:]], axis=1).astype(np.float32)
        self._line.visible = True
        for i, s in enumerate(self._spheres):
            if i >= len(p):
                if s.visible:
                    s.visible = False
                continue
            r = np.maximum(self.coverage_sigmas * std[i], 1e-3)
            s.position = p[i]
            s.scale = (float(r[0]), float(r[1]), float(r[2]))
            if not s.visible:
                s.visible = True
