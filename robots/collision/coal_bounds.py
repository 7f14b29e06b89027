"""Which (configuration, link, coal obstacle) pairs coal must measure, in one compiled pass (§III-D).

The collision scene measures boxes, cylinders and meshes with coal. Most pairs need no coal call:

- every obstacle lies inside its local bounding box, so for a link axis with end points p0, p1 (obstacle
  frame) ``lb = max over the box's 6 face planes of min(plane(p0), plane(p1))`` (a plane's signed distance
  is linear along the segment) is a lower bound of the axis–obstacle distance, and ``lb − r`` of the
  capsule's: a pair whose ``lb − r`` is strictly above the link's nearest distance found so far cannot change
  the link's minimum, its witness points or its nearest obstacle's name (strict: a tie is still measured);
- for a box, the distance from the nearer end point to the box (clamped) is an upper bound; when it equals
  ``lb > 0`` the nearest point is that end point in a face region and the distance is exact without coal.

:func:`coal_candidates` applies the exact box distances in place and returns the remaining pairs, each
link's sorted by lower bound (the nearest obstacle first, so it is measured first and culls the rest),
with the capsule frames coal needs. The scene's Python loop calls coal on them, skipping each pair whose
bound is already beaten, and keeps ties in obstacle order (analytic obstacles first, then the coal ones in
config order): the same nearest obstacle as measuring every pair in that order.

This replaced the numpy version of the same bounds in ``CollisionScene._coal_pass`` (the same formulas;
recorded cycles match to 1e-12); tests compare the culled query with the unculled one (``cull=False``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.compiled import kernel, register_warm_up
from robots.kernel_arrays import as_kernel_array, as_kernel_bools, as_kernel_indices

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

EXACT_TOL_M = 1e-12
"""A box's end-point distance within this of its lower bound is the exact distance [m]."""


@dataclass(frozen=True)
class CoalCandidates:
    """The pairs coal must still measure, grouped by link (row ``i * c + j``), each group by lower bound."""

    count: int
    """How many of the arrays' leading entries are used."""
    row: IntArray
    """(N,) flat (configuration, link) index ``i * c + j``."""
    obstacle: IntArray
    """(N,) index of the coal obstacle (config order of the coal obstacles)."""
    lower_bound: Array
    """(N,) lower bound of the capsule–obstacle distance [m] (``lb − r``)."""
    rotation: Array
    """(N, 3, 3) world rotation of the link capsule's frame (z along its axis)."""
    centre: Array
    """(N, 3) world centre of the link capsule's axis [m]."""
    half_length: Array
    """(N,) half the capsule's axis length [m]."""


@kernel
def _capsule_frame(S: Array, row: int, R_out: Array, c_out: Array, q: int) -> float:
    """Frame of capsule ``S[row]`` (2, 3): rotation (z along the axis) into ``R_out[q]``, the axis centre into
    ``c_out[q]``; returns half the axis length [m]. A zero-length axis takes z = world z."""
    ax = S[row, 1, 0] - S[row, 0, 0]
    ay = S[row, 1, 1] - S[row, 0, 1]
    az = S[row, 1, 2] - S[row, 0, 2]
    length = math.sqrt(ax * ax + ay * ay + az * az)
    if length > 1e-12:
        zx, zy, zz = ax / length, ay / length, az / length
    else:
        zx, zy, zz = 0.0, 0.0, 1.0
    if abs(zx) < 0.9:
        hx, hy, hz = 1.0, 0.0, 0.0
    else:
        hx, hy, hz = 0.0, 1.0, 0.0
    dot = hx * zx + hy * zy + hz * zz
    xx, xy, xz = hx - dot * zx, hy - dot * zy, hz - dot * zz
    nx = math.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / nx, xy / nx, xz / nx
    yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx  # z × x
    R_out[q, 0, 0], R_out[q, 0, 1], R_out[q, 0, 2] = xx, yx, zx
    R_out[q, 1, 0], R_out[q, 1, 1], R_out[q, 1, 2] = xy, yy, zy
    R_out[q, 2, 0], R_out[q, 2, 1], R_out[q, 2, 2] = xz, yz, zz
    for a in range(3):
        c_out[q, a] = 0.5 * (S[row, 0, a] + S[row, 1, a])
    return 0.5 * length


@kernel
def _coal_candidates_kernel(
    S: Array,
    radii: Array,
    T_all: Array,
    box_lo: Array,
    box_hi: Array,
    is_box: BoolArray,
    sources: IntArray,
    limit: float,
    cull: bool,
    best_d: Array,
    best_link: Array,
    best_obst: Array,
    best_idx: IntArray,
    best_k: IntArray,
    lb_work: Array,
    out_row: IntArray,
    out_k: IntArray,
    out_lb: Array,
    out_R: Array,
    out_centre: Array,
    out_half: Array,
) -> int:
    rows = S.shape[0]
    c = radii.shape[0]
    K = T_all.shape[0]
    P = np.empty((2, 3))
    Q_local = np.empty(3)
    L_local = np.empty(3)
    count = 0
    for row in range(rows):
        j = row % c
        r = radii[j]
        # pass 1: each obstacle's lower bound; the exact box distances applied (ties: obstacle order)
        for k in range(K):
            for e in range(2):
                for a in range(3):
                    P[e, a] = (
                        (S[row, e, 0] - T_all[k, 0, 3]) * T_all[k, 0, a]
                        + (S[row, e, 1] - T_all[k, 1, 3]) * T_all[k, 1, a]
                        + (S[row, e, 2] - T_all[k, 2, 3]) * T_all[k, 2, a]
                    )
            lb = -np.inf
            for a in range(3):
                hi = min(P[0, a] - box_hi[k, a], P[1, a] - box_hi[k, a])
                lo = min(box_lo[k, a] - P[0, a], box_lo[k, a] - P[1, a])
                lb = max(lb, max(hi, lo))
            lb_work[k] = lb
            if not is_box[k] or lb <= 0.0:
                continue
            ub0, ub1 = 0.0, 0.0
            for e in range(2):
                s2 = 0.0
                for a in range(3):
                    g = P[e, a] - min(max(P[e, a], box_lo[k, a]), box_hi[k, a])
                    s2 += g * g
                if e == 0:
                    ub0 = math.sqrt(s2)
                else:
                    ub1 = math.sqrt(s2)
            e = 0 if ub0 <= ub1 else 1  # the nearer end point (the first of equals)
            ub = ub0 if e == 0 else ub1
            if ub - lb > EXACT_TOL_M:
                continue
            lb_work[k] = np.nan  # exact: never a coal candidate
            d = ub - r
            i = row // c
            if d < best_d[i, j] or (d == best_d[i, j] and best_k[i, j] > k):
                best_d[i, j] = d
                best_idx[i, j] = sources[k]
                best_k[i, j] = k
                for b in range(3):  # witness points in the obstacle frame
                    qb = min(max(P[e, b], box_lo[k, b]), box_hi[k, b])
                    Q_local[b] = qb
                    L_local[b] = P[e, b] + r * ((qb - P[e, b]) / ub)  # along the unit link → box
                for a in range(3):  # to the world: R · p + t
                    best_link[i, j, a] = (
                        L_local[0] * T_all[k, a, 0] + L_local[1] * T_all[k, a, 1] + L_local[2] * T_all[k, a, 2]
                    ) + T_all[k, a, 3]
                    best_obst[i, j, a] = (
                        Q_local[0] * T_all[k, a, 0] + Q_local[1] * T_all[k, a, 1] + Q_local[2] * T_all[k, a, 2]
                    ) + T_all[k, a, 3]
        # pass 2: the pairs coal must measure, nearest bound first
        i = row // c
        first = count
        for k in range(K):
            lb = lb_work[k]
            if lb != lb:  # nan: exact box
                continue
            bound = lb - r
            if not bound < limit:
                continue
            if cull and bound > best_d[i, j]:
                continue
            q = count  # insertion by bound (stable: equal bounds keep obstacle order)
            while q > first and out_lb[q - 1] > bound:
                out_row[q] = out_row[q - 1]
                out_k[q] = out_k[q - 1]
                out_lb[q] = out_lb[q - 1]
                q -= 1
            out_row[q] = row
            out_k[q] = k
            out_lb[q] = bound
            count += 1
        if count > first:
            half = _capsule_frame(S, row, out_R, out_centre, first)
            for q in range(first, count):
                out_half[q] = half
                if q > first:
                    out_R[q] = out_R[first]
                    out_centre[q] = out_centre[first]
    return count


def coal_candidates(
    segments: Array,
    radii: Array,
    T_world_obstacles: Array,
    box_min: Array,
    box_max: Array,
    is_box: BoolArray,
    sources: IntArray,
    best_d: Array,
    best_link: Array,
    best_obst: Array,
    best_idx: IntArray,
    best_k: IntArray,
    *,
    cutoff: float = np.inf,
    cull: bool = True,
) -> CoalCandidates:
    """Apply the exact box distances to the nearest (in place) and list the pairs coal must measure.

    segments: (n, c, 2, 3) link capsule axes [m], radii (c,) [m]; T_world_obstacles (K, 4, 4) the coal
    obstacles' poses, box_min, box_max (K, 3) their local bounding boxes [m], is_box (K,), sources (K,) the
    index each has in the scene's names. best_d (n, c) [m], best_link, best_obst (n, c, 3) [m], best_idx
    (n, c): the nearest so far (the analytic obstacles'), updated in place; best_k (n, c): the coal obstacle
    of each nearest (−1: not a coal one), updated in place. cutoff [m]: pairs whose bound is not below it are
    not listed. cull=False lists every pair that is not an exact box (the reference the tests compare with).
    The arrays must be C-contiguous and writeable (the scene allocates them).
    """
    n, c = best_d.shape
    K = T_world_obstacles.shape[0]
    if segments.shape != (n, c, 2, 3) or radii.shape != (c,) or T_world_obstacles.shape[1:] != (4, 4):
        raise ValueError(f"segments ({n}, {c}, 2, 3), radii ({c},), poses (K, 4, 4) expected")
    if box_min.shape != (K, 3) or box_max.shape != (K, 3) or is_box.shape != (K,) or sources.shape != (K,):
        raise ValueError(f"box_min, box_max ({K}, 3), is_box, sources ({K},) expected")
    N = n * c * K
    out = CoalCandidates(
        count=0,
        row=np.empty(N, dtype=np.int64),
        obstacle=np.empty(N, dtype=np.int64),
        lower_bound=np.empty(N),
        rotation=np.empty((N, 3, 3)),
        centre=np.empty((N, 3)),
        half_length=np.empty(N),
    )
    count = _coal_candidates_kernel(
        as_kernel_array(segments).reshape(n * c, 2, 3),
        as_kernel_array(radii),
        as_kernel_array(T_world_obstacles),
        as_kernel_array(box_min),
        as_kernel_array(box_max),
        as_kernel_bools(is_box),
        as_kernel_indices(sources),
        float(cutoff),
        bool(cull),
        best_d,
        best_link,
        best_obst,
        best_idx,
        best_k,
        np.empty(K),
        out.row,
        out.obstacle,
        out.lower_bound,
        out.rotation,
        out.centre,
        out.half_length,
    )
    return CoalCandidates(
        count=int(count),
        row=out.row,
        obstacle=out.obstacle,
        lower_bound=out.lower_bound,
        rotation=out.rotation,
        centre=out.centre,
        half_length=out.half_length,
    )


def _warm_up() -> None:
    S = np.array([[[[0.0, 0.0, 0.5], [0.0, 0.0, 1.0]], [[0.3, 0.0, 0.5], [0.4, 0.0, 2.0]]]])
    T = np.eye(4)[None].repeat(2, axis=0)
    T[1, :3, 3] = (1.0, 0.0, 0.0)
    for cull in (True, False):
        coal_candidates(
            S,
            np.array([0.05, 0.05]),
            T,
            np.full((2, 3), -0.1),
            np.full((2, 3), 0.1),
            np.array([True, False]),
            np.array([0, 1]),
            np.full((1, 2), np.inf),
            np.zeros((1, 2, 3)),
            np.zeros((1, 2, 3)),
            np.full((1, 2), -1, dtype=np.int64),
            np.full((1, 2), -1, dtype=np.int64),
            cutoff=np.inf if cull else 1.0,
            cull=cull,
        )


register_warm_up(_warm_up)
