"""Exact geometric line of sight: BS-UAV segments against the building boxes
(docs/model.md, section 4).

Each building is the box [x_min, x_max] x [y_min, y_max] x [0, h]. A segment is blocked when it
passes through the interior of a box (slab test; grazing a face or an edge counts as LoS). To stay
fast, buildings are bucketed on a uniform 2-D grid and only the buckets crossed by the part of the
segment that is lower than the tallest building are visited (Amanatides-Woo traversal).
"""

from __future__ import annotations

import numba as nb
import numpy as np

_EPS = 1e-12


@nb.njit(cache=True, inline="always")
def _slab(p, d, lo, hi, t_in, t_out):
    """Clip the parameter interval [t_in, t_out] to one slab lo < p + t d < hi."""
    if abs(d) < _EPS:
        if p <= lo or p >= hi:
            return 1.0, 0.0
        return t_in, t_out
    ta = (lo - p) / d
    tb = (hi - p) / d
    if ta > tb:
        ta, tb = tb, ta
    return max(t_in, ta), min(t_out, tb)


@nb.njit(cache=True, inline="always")
def segment_hits_box(x0, y0, z0, x1, y1, z1, bx0, by0, bx1, by1, bh) -> bool:
    """True if the segment p0->p1 passes through the interior of the box (slab method)."""
    t_in, t_out = _slab(x0, x1 - x0, bx0, bx1, 0.0, 1.0)
    if t_in >= t_out:
        return False
    t_in, t_out = _slab(y0, y1 - y0, by0, by1, t_in, t_out)
    if t_in >= t_out:
        return False
    t_in, t_out = _slab(z0, z1 - z0, 0.0, bh, t_in, t_out)
    return t_in < t_out


@nb.njit(cache=True)
def _blocked(x0, y0, z0, x1, y1, z1, boxes, starts, items, grid_origin, bucket, nbx, nby, h_max):
    # Only the part of the segment below the tallest roof can be blocked.
    dz = z1 - z0
    ta, tb = 0.0, 1.0
    if abs(dz) < _EPS:
        if z0 >= h_max:
            return False
    elif dz > 0:
        tb = min(1.0, (h_max - z0) / dz)
    else:
        ta = max(0.0, (h_max - z0) / dz)
    if ta >= tb:
        return False
    dx, dy = x1 - x0, y1 - y0
    sx, sy = x0 + ta * dx - grid_origin, y0 + ta * dy - grid_origin
    ex, ey = x0 + tb * dx - grid_origin, y0 + tb * dy - grid_origin
    ix = min(max(int(np.floor(sx / bucket)), 0), nbx - 1)
    iy = min(max(int(np.floor(sy / bucket)), 0), nby - 1)
    ix_end = min(max(int(np.floor(ex / bucket)), 0), nbx - 1)
    iy_end = min(max(int(np.floor(ey / bucket)), 0), nby - 1)
    step_x = 1 if dx > 0 else -1
    step_y = 1 if dy > 0 else -1
    # t (in units of the whole segment) at which the next bucket wall is crossed, per axis.
    inf = np.inf
    if abs(dx) < _EPS:
        t_max_x, t_delta_x = inf, inf
    else:
        wall = (ix + (1 if dx > 0 else 0)) * bucket
        t_max_x = (wall - (x0 - grid_origin)) / dx
        t_delta_x = bucket / abs(dx)
    if abs(dy) < _EPS:
        t_max_y, t_delta_y = inf, inf
    else:
        wall = (iy + (1 if dy > 0 else 0)) * bucket
        t_max_y = (wall - (y0 - grid_origin)) / dy
        t_delta_y = bucket / abs(dy)
    for _ in range(nbx + nby + 2):
        b = iy * nbx + ix
        for j in range(starts[b], starts[b + 1]):
            k = items[j]
            if segment_hits_box(
                x0,
                y0,
                z0,
                x1,
                y1,
                z1,
                boxes[k, 0],
                boxes[k, 1],
                boxes[k, 2],
                boxes[k, 3],
                boxes[k, 4],
            ):
                return True
        if ix == ix_end and iy == iy_end:
            break
        if t_max_x < t_max_y:
            if t_max_x > tb:
                break
            ix += step_x
            t_max_x += t_delta_x
        else:
            if t_max_y > tb:
                break
            iy += step_y
            t_max_y += t_delta_y
        if ix < 0 or iy < 0 or ix >= nbx or iy >= nby:
            break
    return False


@nb.njit(cache=True, parallel=True)
def _los_kernel(sites, points, boxes, starts, items, grid_origin, bucket, nbx, nby, h_max):
    n_sites, n_pts = sites.shape[0], points.shape[0]
    out = np.empty((n_sites, n_pts), dtype=np.uint8)
    for p in nb.prange(n_pts):
        for s in range(n_sites):
            blocked = _blocked(
                sites[s, 0],
                sites[s, 1],
                sites[s, 2],
                points[p, 0],
                points[p, 1],
                points[p, 2],
                boxes,
                starts,
                items,
                grid_origin,
                bucket,
                nbx,
                nby,
                h_max,
            )
            out[s, p] = 0 if blocked else 1
    return out


@nb.njit(cache=True, parallel=True)
def los_brute_force(sites, points, boxes):
    """Reference: every segment against every box (for tests and benchmarks)."""
    n_sites, n_pts = sites.shape[0], points.shape[0]
    out = np.ones((n_sites, n_pts), dtype=np.uint8)
    for p in nb.prange(n_pts):
        for s in range(n_sites):
            for k in range(boxes.shape[0]):
                if segment_hits_box(
                    sites[s, 0],
                    sites[s, 1],
                    sites[s, 2],
                    points[p, 0],
                    points[p, 1],
                    points[p, 2],
                    boxes[k, 0],
                    boxes[k, 1],
                    boxes[k, 2],
                    boxes[k, 3],
                    boxes[k, 4],
                ):
                    out[s, p] = 0
                    break
    return out


def _bucket_index(boxes: np.ndarray, origin: float, bucket: float, nb_side: int):
    """CSR lists of the buildings overlapping each bucket."""
    lists: list[list[int]] = [[] for _ in range(nb_side * nb_side)]
    for k, (x0, y0, x1, y1, _h) in enumerate(boxes):
        i0 = max(int(np.floor((x0 - origin) / bucket)), 0)
        i1 = min(int(np.floor((x1 - origin) / bucket)), nb_side - 1)
        j0 = max(int(np.floor((y0 - origin) / bucket)), 0)
        j1 = min(int(np.floor((y1 - origin) / bucket)), nb_side - 1)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                lists[j * nb_side + i].append(k)
    starts = np.zeros(len(lists) + 1, dtype=np.int64)
    starts[1:] = np.cumsum([len(lst) for lst in lists])
    items = np.fromiter((k for lst in lists for k in lst), dtype=np.int64, count=int(starts[-1]))
    return starts, items


def line_of_sight(
    sites: np.ndarray, points: np.ndarray, boxes: np.ndarray, area_m: float, bucket_m: float = 25.0
) -> np.ndarray:
    """LoS flags (B, M) uint8 for B sites (x, y, z) and M points (x, y, z) in a square area."""
    sites = np.ascontiguousarray(sites, dtype=np.float64)
    points = np.ascontiguousarray(points, dtype=np.float64)
    boxes = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 5)
    if boxes.shape[0] == 0:
        return np.ones((sites.shape[0], points.shape[0]), dtype=np.uint8)
    nb_side = max(1, int(np.ceil(area_m / bucket_m)))
    starts, items = _bucket_index(boxes, 0.0, bucket_m, nb_side)
    h_max = float(boxes[:, 4].max())
    return _los_kernel(
        sites, points, boxes, starts, items, 0.0, float(bucket_m), nb_side, nb_side, h_max
    )
