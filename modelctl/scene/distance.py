"""Compiled distances of points to posed boxes (numba), for the station rules.

``boxes`` is packed once as (B, 15): rotation row-major (0-8), centre (9-11), half edge
lengths (12-14). :func:`box_margins` gives, for each of the selected points, the smallest
signed distance to any box minus the point's radius, the unit gradient of that distance
(the direction that leaves the nearest box fastest) and which box it is: one call per
rule per cycle, no allocation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from modelctl.scene.obstacle import Box


def pack_boxes(boxes: Sequence[Box]) -> np.ndarray:
    out = np.zeros((len(boxes), 15))
    for k, b in enumerate(boxes):
        out[k, 0:9] = b.pose[:3, :3].reshape(9)
        out[k, 9:12] = b.pose[:3, 3]
        out[k, 12:15] = b.half
    return out


@njit(cache=True, nogil=True)
def box_margins(points: np.ndarray, rows: np.ndarray, radius: np.ndarray, boxes: np.ndarray,
                out_m: np.ndarray, out_n: np.ndarray, out_box: np.ndarray) -> float:
    """For each k: out_m[k] = min_b sd(points[rows[k]], box_b) - radius[k]; out_n[k] the
    unit gradient of sd for the nearest box out_box[k]. Returns min_k out_m[k]."""
    best_all = math.inf
    local = np.empty(3)
    d = np.empty(3)
    for k in range(rows.shape[0]):
        p = points[rows[k]]
        best = math.inf
        for b in range(boxes.shape[0]):
            bx = boxes[b]
            # local = R^T (p - c)
            for i in range(3):
                s = 0.0
                for j in range(3):
                    s += bx[3 * j + i] * (p[j] - bx[9 + j])
                local[i] = s
            outside = 0.0
            inside = -math.inf
            for i in range(3):
                d[i] = abs(local[i]) - bx[12 + i]
                if d[i] > 0.0:
                    outside += d[i] * d[i]
                if d[i] > inside:
                    inside = d[i]
            sd = math.sqrt(outside) if outside > 0.0 else inside
            if sd < best:
                best = sd
                out_box[k] = b
                # gradient in the box frame, then to the world: n = R g
                g0 = 0.0
                g1 = 0.0
                g2 = 0.0
                if outside > 0.0:
                    inv = 1.0 / sd
                    g0 = math.copysign(max(d[0], 0.0), local[0]) * inv
                    g1 = math.copysign(max(d[1], 0.0), local[1]) * inv
                    g2 = math.copysign(max(d[2], 0.0), local[2]) * inv
                else:
                    a = 0
                    if d[1] > d[a]:
                        a = 1
                    if d[2] > d[a]:
                        a = 2
                    sgn = 1.0 if local[a] >= 0.0 else -1.0
                    if a == 0:
                        g0 = sgn
                    elif a == 1:
                        g1 = sgn
                    else:
                        g2 = sgn
                for i in range(3):
                    out_n[k, i] = bx[3 * i] * g0 + bx[3 * i + 1] * g1 + bx[3 * i + 2] * g2
        out_m[k] = best - radius[k]
        if out_m[k] < best_all:
            best_all = out_m[k]
    return best_all
