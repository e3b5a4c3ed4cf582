"""Line of sight between cell centres, blocked by the hexagonal tiles of occluded cells."""

from __future__ import annotations

import math

import numba
import numpy as np

#: The lab's tile rotation: 30 degrees converted to radians twice (see the reference README).
LAB_TILE_ROTATION_DEG = math.radians(30.0)
#: Offset applied to tile edges so that a sight line that only touches a tile is blocked (>0) or not (<0).
TOUCH_EPSILON = 1e-9


def tile_vertices(centres: np.ndarray, radius: float, rotation_deg: float) -> np.ndarray:
    """Vertices ``(M, 6, 2)`` of hexagonal tiles: ``centre + radius * (sin t, cos t)``, t = rotation + k*60 deg.

    Angles are measured from +y, clockwise, as the lab's code does.
    """
    t = np.radians(rotation_deg + 60.0 * np.arange(6))
    offsets = radius * np.column_stack((np.sin(t), np.cos(t)))
    return centres[:, None, :] + offsets[None, :, :]


@numba.njit(cache=True, nogil=True)
def _segment_hits_convex(px, py, qx, qy, verts, eps):
    """Cyrus-Beck clipping of segment p->q against a convex polygon grown (eps>0) or shrunk (eps<0)."""
    n = verts.shape[0]
    # Orientation of the polygon, so that edge normals point outwards whatever the vertex order.
    area = 0.0
    for i in range(n):
        j = (i + 1) % n
        area += verts[i, 0] * verts[j, 1] - verts[j, 0] * verts[i, 1]
    sign = 1.0 if area > 0 else -1.0
    t0, t1 = 0.0, 1.0
    dx, dy = qx - px, qy - py
    for i in range(n):
        j = (i + 1) % n
        ex, ey = verts[j, 0] - verts[i, 0], verts[j, 1] - verts[i, 1]
        norm = math.hypot(ex, ey)
        # outward unit normal
        nx, ny = sign * ey / norm, -sign * ex / norm
        # f(t) = n . (p + t d - v) - eps <= 0 inside
        f0 = nx * (px - verts[i, 0]) + ny * (py - verts[i, 1]) - eps
        fd = nx * dx + ny * dy
        if fd == 0.0:
            if f0 > 0.0:
                return False
        else:
            t = -f0 / fd
            if fd < 0.0:
                if t > t0:
                    t0 = t
            else:
                if t < t1:
                    t1 = t
            if t0 > t1:
                return False
    return True


@numba.njit(cache=True, nogil=True)
def _visibility(centres, free, obstacle_ids, verts, tile_radius, eps):
    n = centres.shape[0]
    vis = np.zeros((n, n), dtype=np.bool_)
    m = obstacle_ids.shape[0]
    reach = tile_radius + abs(eps) + 1e-12
    for a in range(n):
        if not free[a]:
            continue
        vis[a, a] = True
        ax, ay = centres[a, 0], centres[a, 1]
        for b in range(a + 1, n):
            if not free[b]:
                continue
            bx, by = centres[b, 0], centres[b, 1]
            dx, dy = bx - ax, by - ay
            seg2 = dx * dx + dy * dy
            minx, maxx = min(ax, bx) - reach, max(ax, bx) + reach
            miny, maxy = min(ay, by) - reach, max(ay, by) + reach
            blocked = False
            for k in range(m):
                o = obstacle_ids[k]
                ox, oy = centres[o, 0], centres[o, 1]
                if ox < minx or ox > maxx or oy < miny or oy > maxy:
                    continue
                # distance from the tile centre to the segment: only tiles within reach can block
                t = ((ox - ax) * dx + (oy - ay) * dy) / seg2
                t = min(1.0, max(0.0, t))
                cx, cy = ax + t * dx - ox, ay + t * dy - oy
                if cx * cx + cy * cy > reach * reach:
                    continue
                if _segment_hits_convex(ax, ay, bx, by, verts[k], eps):
                    blocked = True
                    break
            if not blocked:
                vis[a, b] = True
                vis[b, a] = True
    return vis


def visibility_matrix(
    centres: np.ndarray,
    free: np.ndarray,
    tiles: str = "exact",
    touch: str = "blocks",
    tile_scale: float = 1.0,
) -> np.ndarray:
    """Symmetric ``(N, N)`` bool matrix: whether the centres of two free cells see each other.

    ``centres`` are in units of the neighbour spacing. A sight line is blocked by the tile of any
    occluded cell; ``tiles="exact"`` uses pointy-top tiles (vertices at 0 + k*60 degrees) that tile the
    layout, ``tiles="lab"`` the lab's tiles at 0.5236 + k*60 degrees. ``touch`` says whether a line
    that only touches a tile is blocked. Occluded cells see nothing, not even themselves.
    """
    radius = tile_scale / math.sqrt(3.0)
    rotation = LAB_TILE_ROTATION_DEG if tiles == "lab" else 0.0
    obstacle_ids = np.flatnonzero(~free).astype(np.int64)
    verts = tile_vertices(centres[obstacle_ids], radius, rotation)
    eps = TOUCH_EPSILON if touch == "blocks" else -TOUCH_EPSILON
    return _visibility(np.ascontiguousarray(centres, dtype=np.float64), free.astype(np.bool_), obstacle_ids, verts, radius, eps)
