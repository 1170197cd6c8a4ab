"""A* on an occupancy grid with the thesis's three augmentations (numpy + numba).

* **Connecting distance k** (thesis §4.2; Ueland et al. 2017): the neighbour
  set is every *unique* direction (Δrow, Δcol) with max(|Δrow|, |Δcol|) ≤ k and
  gcd(|Δrow|, |Δcol|) = 1 — 8 directions for k = 1, 176 for k = 8.
* **Exact line check**: an edge is allowed only if no occupied cell touches
  the segment between the two cell centres.  The cells are precomputed per
  direction by clipping the segment against every cell of its bounding box
  (closed squares, so passing exactly through a corner blocks as well: no
  corner cutting).
* **Proximity weights** (eqs. 4.1, 4.2): each edge's length is multiplied by the
  *largest* weight w ≥ 1 of the cells it touches (the thesis takes the maximum
  along the edge).  The thesis *adds* node weights; with long edges that would
  make the penalty depend on how many nodes a path visits, so the weight here
  scales metres travelled — the same intent, independent of k.
* **Turn penalty** r·θ² (eq. 4.3) with θ the angle between the incoming and the
  outgoing direction, from a precomputed D×D table (no trigonometry in the loop).

Two searches share one compiled kernel:

* ``heading_aware=False`` (the planner's default) — the thesis's search: the state is the cell and the
  turn penalty uses the parent pointer's direction.  With r > 0 the cost of
  reaching a cell then depends on how it was reached, which the state does not
  record, so A* is *not* optimal for the cost it claims (it is exact for r = 0).
* ``heading_aware=True`` — state = cell × incoming direction.  The turn
  penalty is then an ordinary edge cost, A* is optimal for it, and a minimum
  turning radius is enforced by forbidding heading changes larger than
  (ℓ_in + ℓ_out)/(2 R_min) at a vertex (a polyline approximating a circle of
  radius R turns by ℓ/R per edge of length ℓ).

Heuristics (both admissible and consistent): the cell search uses the
Euclidean distance to the goal (every edge costs at least its length: w ≥ 1,
penalties ≥ 0); the heading-aware search uses the exact cost-to-go of the cell
graph *without* turn penalties, from one backward Dijkstra over the cells —
a lower bound that already knows the obstacles and weights.
"""

from __future__ import annotations

import math

import numpy as np

try:  # numba compiles the search loop; see the README for why it is a dependency
    from numba import njit
except ImportError:  # pragma: no cover - the pure-Python fallback is ~100x slower
    def njit(*a, **k):
        if a and callable(a[0]):
            return a[0]
        return lambda f: f

__all__ = ["neighbour_directions", "edge_cells", "DirectionTables", "direction_tables", "search", "SearchResult", "path_cost"]


def neighbour_directions(k: int) -> np.ndarray:
    """Unique directions (Δrow, Δcol) up to connecting distance k, sorted by angle; (D, 2) int."""
    if k < 1:
        raise ValueError(f"connecting distance must be >= 1, got {k}")
    dirs = [(dr, dc) for dr in range(-k, k + 1) for dc in range(-k, k + 1)
            if (dr, dc) != (0, 0) and math.gcd(abs(dr), abs(dc)) == 1]
    dirs.sort(key=lambda d: math.atan2(d[1], -d[0]))  # by compass bearing (north = -row)
    return np.array(dirs, dtype=np.int64)


def edge_cells(dr: int, dc: int) -> np.ndarray:
    """Offsets of the cells (other than the start) whose closed square touches the
    segment from the centre of cell (0, 0) to the centre of cell (dr, dc)."""
    p0 = np.array([0.5, 0.5])
    d = np.array([dr, dc], float)
    out = []
    for i in range(min(0, dr), max(0, dr) + 1):
        for j in range(min(0, dc), max(0, dc) + 1):
            if (i, j) == (0, 0):
                continue
            # Liang–Barsky clip of p0 + t d, t ∈ [0, 1], against [i, i+1] × [j, j+1] (closed, with tolerance).
            t0, t1, eps = 0.0, 1.0, 1e-9
            ok = True
            for axis, lo, hi in ((0, i - eps, i + 1 + eps), (1, j - eps, j + 1 + eps)):
                if d[axis] == 0.0:
                    if not (lo <= p0[axis] <= hi):
                        ok = False
                    continue
                ta, tb = (lo - p0[axis]) / d[axis], (hi - p0[axis]) / d[axis]
                t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
            if ok and t0 <= t1:
                out.append((i, j))
    return np.array(out, dtype=np.int64)


class DirectionTables:
    """Precomputed per-direction data for one connecting distance."""

    def __init__(self, k: int):
        self.k = k
        self.dirs = neighbour_directions(k)
        D = len(self.dirs)
        cells = [edge_cells(int(dr), int(dc)) for dr, dc in self.dirs]
        self.ncell = np.array([len(c) for c in cells], dtype=np.int64)
        self.cells = np.zeros((D, int(self.ncell.max()), 2), dtype=np.int64)
        for i, c in enumerate(cells):
            self.cells[i, : len(c)] = c
        self.length = np.hypot(self.dirs[:, 0], self.dirs[:, 1]).astype(np.float64)  # in cells
        # bearing of each direction (rad, clockwise from north; north = −row)
        self.bearing = np.arctan2(self.dirs[:, 1], -self.dirs[:, 0])
        diff = self.bearing[None, :] - self.bearing[:, None]
        self.theta = np.abs((diff + np.pi) % (2 * np.pi) - np.pi)  # (D_in, D_out) turn angle, rad

    def nearest(self, heading_rad: float) -> int:
        """Index of the direction nearest to a compass heading (rad)."""
        return int(np.argmin(np.abs((self.bearing - heading_rad + np.pi) % (2 * np.pi) - np.pi)))

    def turn_table(self, r: float, resolution: float, min_turn_radius: float | None) -> np.ndarray:
        """r·θ² (m), with +inf where the heading change exceeds the minimum-radius limit."""
        tab = r * self.theta**2
        if min_turn_radius is not None and min_turn_radius > 0:
            l_m = self.length * resolution
            limit = (l_m[:, None] + l_m[None, :]) / (2.0 * min_turn_radius)
            tab = np.where(self.theta <= limit + 1e-12, tab, np.inf)
        return np.ascontiguousarray(tab)


_TABLES: dict[int, DirectionTables] = {}


def direction_tables(k: int) -> DirectionTables:
    if k not in _TABLES:
        _TABLES[k] = DirectionTables(k)
    return _TABLES[k]


@njit(cache=True)
def _heap_push(keys, vals, n, key, val):
    if n >= keys.shape[0]:
        nk = np.empty(keys.shape[0] * 2, keys.dtype)
        nv = np.empty(vals.shape[0] * 2, vals.dtype)
        nk[:n] = keys[:n]
        nv[:n] = vals[:n]
        keys, vals = nk, nv
    i = n
    keys[i] = key
    vals[i] = val
    while i > 0:
        p = (i - 1) >> 1
        if keys[p] <= keys[i]:
            break
        keys[p], keys[i] = keys[i], keys[p]
        vals[p], vals[i] = vals[i], vals[p]
        i = p
    return keys, vals, n + 1


@njit(cache=True)
def _heap_pop(keys, vals, n):
    key, val = keys[0], vals[0]
    n -= 1
    keys[0] = keys[n]
    vals[0] = vals[n]
    i = 0
    while True:
        l = 2 * i + 1
        if l >= n:
            break
        c = l
        if l + 1 < n and keys[l + 1] < keys[l]:
            c = l + 1
        if keys[i] <= keys[c]:
            break
        keys[c], keys[i] = keys[i], keys[c]
        vals[c], vals[i] = vals[i], vals[c]
        i = c
    return key, val, n


@njit(cache=True)
def _astar(wpad, sr, sc, sd, gr, gc, dirs, cells, ncell, length, turn, heading_aware, res, htab):
    # wpad: cell weights padded by k cells, +inf on obstacles and the border, so
    # no neighbour or line-check cell can fall outside the array.
    H, W = wpad.shape
    D = dirs.shape[0]
    ncells = H * W
    nstates = ncells * D if heading_aware else ncells
    g = np.full(nstates, np.inf)
    parent = np.full(nstates, -1, np.int32)
    closed = np.zeros(nstates, np.bool_)
    din = np.full(ncells, -1, np.int64)  # thesis mode: incoming direction of a cell
    # Heading-aware mode expands a cell once per incoming direction: cache each
    # edge's cost factor (max weight; +inf = blocked) the first time it is checked.
    edge_w = np.full((ncells if heading_aware else 1, D), np.nan)
    keys = np.empty(1 << 16, np.float64)
    vals = np.empty(1 << 16, np.int64)
    n = 0
    start_cell = sr * W + sc
    if heading_aware:
        s0 = start_cell * D + (sd if sd >= 0 else 0)
    else:
        s0 = start_cell
        din[start_cell] = sd
    g[s0] = 0.0
    h0 = htab[sr, sc]
    keys, vals, n = _heap_push(keys, vals, n, h0, s0)
    expanded = 0
    goal_state = -1
    while n > 0:
        f, s, n = _heap_pop(keys, vals, n)
        if closed[s]:
            continue
        closed[s] = True
        expanded += 1
        if heading_aware:
            cell = s // D
            d_in = s % D
            if sd < 0 and s == s0:
                d_in = -1
        else:
            cell = s
            d_in = din[cell]
        r = cell // W
        c = cell % W
        if r == gr and c == gc:
            goal_state = s
            break
        gs = g[s]
        w0 = wpad[r, c]
        for d in range(D):
            rr = r + dirs[d, 0]
            cc = c + dirs[d, 1]
            tc = 0.0
            if d_in >= 0:
                tc = turn[d_in, d]
                if not tc < np.inf:
                    continue
            ncell_id = rr * W + cc
            t = ncell_id * D + d if heading_aware else ncell_id
            if closed[t]:
                continue
            # lower bound of the new cost (w_max ≥ w0): skip the line check when it cannot improve
            if gs + length[d] * res * w0 + tc >= g[t]:
                continue
            cached = heading_aware and not np.isnan(edge_w[cell, d])
            if cached:
                wmax = edge_w[cell, d]
                if not wmax < np.inf:
                    continue
            else:
                ok = True
                wmax = w0
                for m in range(ncell[d]):
                    wc = wpad[r + cells[d, m, 0], c + cells[d, m, 1]]
                    if wc == np.inf:
                        ok = False
                        break
                    if wc > wmax:
                        wmax = wc
                if heading_aware:
                    edge_w[cell, d] = wmax if ok else np.inf
                if not ok:
                    continue
            gn = gs + length[d] * res * wmax + tc
            if gn < g[t]:
                g[t] = gn
                parent[t] = s
                if not heading_aware:
                    din[ncell_id] = d
                hn = htab[rr, cc]
                if hn < np.inf:
                    keys, vals, n = _heap_push(keys, vals, n, gn + hn, t)
    if goal_state < 0:
        return np.zeros((0, 2), np.int64), np.inf, expanded, g
    # reconstruct
    count = 0
    s = goal_state
    while s >= 0:
        count += 1
        s = parent[s]
    out = np.empty((count, 2), np.int64)
    s = goal_state
    i = count - 1
    while s >= 0:
        cell = s // D if heading_aware else s
        out[i, 0] = cell // W
        out[i, 1] = cell % W
        i -= 1
        s = parent[s]
    return out, g[goal_state], expanded, g


class SearchResult:
    """Cells of the path (N, 2) [row, col], its cost (m-equivalent), nodes expanded, runtime (s) of
    the search alone, and ``compile_s``: the one-off cost of numba compiling the search loop (or
    loading it from its disk cache) in this process, 0 after the first search."""

    def __init__(self, cells, cost, expanded, runtime_s, compile_s=0.0):
        self.cells, self.cost, self.expanded, self.runtime_s = cells, cost, expanded, runtime_s
        self.compile_s = compile_s

    @property
    def found(self) -> bool:
        return len(self.cells) > 0


_WARM = False


def warm_up() -> float:
    """Compile (or load from numba's cache) the search loop on a 6×6 grid, once per process;
    returns the seconds it took (0 when already done), so a search's runtime is the search alone."""
    global _WARM
    if _WARM:
        return 0.0
    import time

    t0 = time.perf_counter()
    tab = direction_tables(8)
    w = np.ones((6, 6))
    w[0, :] = w[-1, :] = w[:, 0] = w[:, -1] = np.inf
    _astar(w, 1, 1, -1, 4, 4, tab.dirs, tab.cells, tab.ncell, tab.length, tab.turn_table(0.0, 1.0, None), False, 1.0,
           np.zeros((6, 6)))
    _WARM = True
    return time.perf_counter() - t0


MAX_STATES = 120_000_000


def search(free: np.ndarray, weight: np.ndarray, start: tuple[int, int], goal: tuple[int, int], *, k: int = 8,
           turn_penalty: float = 0.0, resolution: float = 1.0, heading_aware: bool = True,
           start_heading: float | None = None, min_turn_radius: float | None = None) -> SearchResult:
    """A* from ``start`` to ``goal`` (row, col) on ``free`` (bool) with cell weights ``weight`` (≥ 1).

    ``turn_penalty`` r is in metres per rad²; ``start_heading`` (rad, compass) fixes the
    incoming direction at the start (else the first edge is free of turn penalty).
    """
    import time

    compile_s = warm_up()
    tab = direction_tables(k)
    free_u8 = np.ascontiguousarray(free, dtype=np.bool_)
    weight = np.ascontiguousarray(weight, dtype=np.float64)
    if heading_aware and turn_penalty == 0.0 and not min_turn_radius:
        heading_aware = False  # no turn cost: the cell state is exact and D times smaller
    if heading_aware and free.size * len(tab.dirs) > MAX_STATES:
        raise ValueError(f"heading-aware search would need {free.size * len(tab.dirs):,} states "
                         f"(map {free.shape[0]}x{free.shape[1]}, {len(tab.dirs)} directions); use a smaller "
                         "connecting distance, a coarser map, or the thesis's cell-state search")
    sd = -1 if start_heading is None else tab.nearest(start_heading)
    turn = tab.turn_table(turn_penalty, resolution, min_turn_radius if heading_aware else None)
    t0 = time.perf_counter()
    P = k
    wpad = np.full((free.shape[0] + 2 * P, free.shape[1] + 2 * P), np.inf)
    wpad[P:-P, P:-P] = np.where(free_u8, weight, np.inf)
    sr, sc, gr, gc = int(start[0]) + P, int(start[1]) + P, int(goal[0]) + P, int(goal[1]) + P
    H, W = wpad.shape
    if heading_aware:
        # Exact cost-to-go *without* turn penalties, by a backward Dijkstra over the cells
        # (edges are symmetric): admissible and consistent, and far tighter than the
        # straight line, so the D-times larger state space is explored only near the optimum.
        zero_turn = np.zeros((len(tab.dirs), len(tab.dirs)))
        _, _, _, h = _astar(wpad, gr, gc, -1, -1, -1, tab.dirs, tab.cells, tab.ncell,
                            tab.length, zero_turn, False, float(resolution), np.zeros((H, W)))
        htab = np.ascontiguousarray(h.reshape(H, W))
    else:
        rr, cc = np.mgrid[0:H, 0:W]
        htab = np.hypot(rr - gr, cc - gc) * float(resolution)
    cells, cost, expanded, _ = _astar(wpad, sr, sc, sd, gr, gc, tab.dirs, tab.cells, tab.ncell, tab.length, turn,
                                      heading_aware, float(resolution), htab)
    return SearchResult(cells - P, float(cost), int(expanded), time.perf_counter() - t0, compile_s)


def path_cost(cells: np.ndarray, weight: np.ndarray, k: int, turn_penalty: float, resolution: float,
              start_heading: float | None = None) -> float:
    """The true cost of a cell path under the planner's cost (for comparing searches)."""
    tab = direction_tables(k)
    index = {tuple(d): i for i, d in enumerate(tab.dirs)}
    total = 0.0
    d_prev = None if start_heading is None else tab.nearest(start_heading)
    for (r0, c0), (r1, c1) in zip(cells[:-1], cells[1:]):
        d = index[(int(r1 - r0), int(c1 - c0))]
        w = max([weight[r0, c0]] + [weight[r0 + a, c0 + b] for a, b in tab.cells[d, : tab.ncell[d]]])
        total += tab.length[d] * resolution * w
        if d_prev is not None:
            total += turn_penalty * tab.theta[d_prev, d] ** 2
        d_prev = d
    return total
