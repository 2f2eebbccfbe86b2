"""Neighbour search by a cell list in rank space, with a Verlet skin.

Pairs: j is a neighbour of i (i != j) when |x_i - x_j| < h_i + h_j, i.e. inside the support 2 hbar
of the symmetrised kernel W(r, hbar), hbar = (h_i + h_j)/2.  The relation is symmetric, so pair
loops that sum over the list of i alone (gather, no write to j) are pairwise conservative.

Algorithm (Benz & Asphaug's "linked list in rank space"):
  1. cells of side  c = 2 h_max (1 + skin)  over the used dimensions; every particle gets an int64
     cell key (lexicographic in the cell indices);
  2. the particles are sorted by key (``order``: rank -> particle index);
  3. the occupied cells are the runs of equal keys; for each occupied cell the 3^dim neighbouring
     cells are found by binary search in the sorted list of occupied keys (memory O(N) whatever
     the extent of the particle cloud: ejecta may fly far away);
  4. two passes over cells (parallel): count, then fill a CSR list ``start[k]..start[k+1]``
     of the neighbours of the particle of rank k, with the buffer reused between builds.
A pair is stored when r < (h_i + h_j)(1 + skin).  The list stays valid (it contains every pair
with r < h_i + h_j) as long as every particle has moved less than skin/2 h_i(build) and no h_i
has grown by more than a factor 1 + skin/2 since the build; :meth:`NeighbourList.update` checks
this and rebuilds only then.  skin = 0 gives the exact list (rebuilt whenever anything moved).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = ["NeighbourList", "build_cells", "count_pairs", "fill_pairs", "needs_rebuild", "brute_force_pairs"]

_MAXKEY = 2 ** 62


@njit(cache=True)
def build_cells(x, h, dim, skin, keys, order, cell_key, cell_start, geom):
    """Sort particles into cells.

    Inputs: x (N,3) cm, h (N,) cm, dim, skin.  Outputs written in place: keys (N,) int64 (sorted by
    rank on return), order (N,) int64 rank -> particle, cell_key/cell_start (N+1,) int64, geom (8,)
    f8 = [cell size, xmin0, xmin1, xmin2, n0, n1, n2, unused].  Returns the number of occupied cells.
    """
    n = x.shape[0]
    hmax = 0.0
    for i in range(n):
        if h[i] > hmax:
            hmax = h[i]
    c = 2.0 * hmax * (1.0 + skin)
    lo = np.empty(3)
    hi = np.empty(3)
    for d in range(3):
        lo[d] = 0.0
        hi[d] = 0.0
    for d in range(dim):
        lo[d] = x[0, d]
        hi[d] = x[0, d]
    for i in range(n):
        for d in range(dim):
            if x[i, d] < lo[d]:
                lo[d] = x[i, d]
            if x[i, d] > hi[d]:
                hi[d] = x[i, d]
    # number of cells per used dimension; enlarge the cell if the key would overflow int64
    ncell = np.ones(3, dtype=np.int64)
    while True:
        tot = 1.0
        for d in range(dim):
            ncell[d] = np.int64((hi[d] - lo[d]) / c) + 1
            tot *= ncell[d]
        if tot < _MAXKEY:
            break
        c *= 2.0
    n1 = ncell[1]
    n2 = ncell[2]
    for i in range(n):
        k0 = np.int64((x[i, 0] - lo[0]) / c) if dim >= 1 else 0
        k1 = np.int64((x[i, 1] - lo[1]) / c) if dim >= 2 else 0
        k2 = np.int64((x[i, 2] - lo[2]) / c) if dim >= 3 else 0
        if k0 >= ncell[0]:
            k0 = ncell[0] - 1
        if k1 >= n1:
            k1 = n1 - 1
        if k2 >= n2:
            k2 = n2 - 1
        keys[i] = (k0 * n1 + k1) * n2 + k2
    order[:] = np.argsort(keys, kind="mergesort")
    tmp = keys[order]
    keys[:] = tmp
    nc = 0
    for k in range(n):
        if k == 0 or keys[k] != keys[k - 1]:
            cell_key[nc] = keys[k]
            cell_start[nc] = k
            nc += 1
    cell_start[nc] = n
    geom[0] = c
    for d in range(3):
        geom[1 + d] = lo[d]
        geom[4 + d] = ncell[d]
    return nc


@njit(cache=True, inline="always")
def _find_cell(cell_key, nc, key):
    """Index of ``key`` in the sorted cell_key[:nc], or -1."""
    lo = 0
    hi = nc
    while lo < hi:
        mid = (lo + hi) >> 1
        if cell_key[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    if lo < nc and cell_key[lo] == key:
        return lo
    return -1


@njit(cache=True, inline="always")
def _neighbour_cells(c, cell_key, nc, geom, dim, out):
    """Fill out[:m] with the indices of the occupied cells adjacent to cell c (incl. c); return m."""
    n1 = np.int64(geom[5])
    n2 = np.int64(geom[6])
    n0 = np.int64(geom[4])
    key = cell_key[c]
    k2 = key % n2
    k1 = (key // n2) % n1
    k0 = key // (n1 * n2)
    r1 = 1 if dim >= 2 else 0
    r2 = 1 if dim >= 3 else 0
    m = 0
    for a in range(-1, 2):
        i0 = k0 + a
        if i0 < 0 or i0 >= n0:
            continue
        for b in range(-r1, r1 + 1):
            i1 = k1 + b
            if i1 < 0 or i1 >= n1:
                continue
            for e in range(-r2, r2 + 1):
                i2 = k2 + e
                if i2 < 0 or i2 >= n2:
                    continue
                f = _find_cell(cell_key, nc, (i0 * n1 + i1) * n2 + i2)
                if f >= 0:
                    out[m] = f
                    m += 1
    return m


@njit(parallel=True, cache=True)
def count_pairs(x, h, dim, skin, order, cell_key, cell_start, nc, geom, counts):
    """counts[k] = number of neighbours of the particle of rank k (r < (h_i+h_j)(1+skin))."""
    f2 = (1.0 + skin) ** 2
    for c in prange(nc):
        cells = np.empty(27, dtype=np.int64)
        m = _neighbour_cells(c, cell_key, nc, geom, dim, cells)
        for k in range(cell_start[c], cell_start[c + 1]):
            i = order[k]
            xi0 = x[i, 0]
            xi1 = x[i, 1]
            xi2 = x[i, 2]
            hi = h[i]
            cnt = 0
            for a in range(m):
                cc = cells[a]
                for kk in range(cell_start[cc], cell_start[cc + 1]):
                    j = order[kk]
                    d0 = xi0 - x[j, 0]
                    d1 = xi1 - x[j, 1]
                    d2 = xi2 - x[j, 2]
                    r2 = d0 * d0 + d1 * d1 + d2 * d2
                    s = hi + h[j]
                    if r2 < s * s * f2 and j != i:
                        cnt += 1
            counts[k] = cnt


@njit(parallel=True, cache=True)
def fill_pairs(x, h, dim, skin, order, cell_key, cell_start, nc, geom, start, nb):
    """Write the neighbour indices of rank k into nb[start[k]:start[k+1]] (same test as count)."""
    f2 = (1.0 + skin) ** 2
    for c in prange(nc):
        cells = np.empty(27, dtype=np.int64)
        m = _neighbour_cells(c, cell_key, nc, geom, dim, cells)
        for k in range(cell_start[c], cell_start[c + 1]):
            i = order[k]
            xi0 = x[i, 0]
            xi1 = x[i, 1]
            xi2 = x[i, 2]
            hi = h[i]
            p = start[k]
            for a in range(m):
                cc = cells[a]
                for kk in range(cell_start[cc], cell_start[cc + 1]):
                    j = order[kk]
                    d0 = xi0 - x[j, 0]
                    d1 = xi1 - x[j, 1]
                    d2 = xi2 - x[j, 2]
                    r2 = d0 * d0 + d1 * d1 + d2 * d2
                    s = hi + h[j]
                    if r2 < s * s * f2 and j != i:
                        nb[p] = j
                        p += 1


@njit(cache=True)
def _prefix(counts, start):
    start[0] = 0
    for k in range(counts.shape[0]):
        start[k + 1] = start[k] + counts[k]
    return start[counts.shape[0]]


@njit(cache=True)
def needs_rebuild(x, h, x_build, h_build, skin):
    """True when some particle moved more than skin/2 h_build or h grew beyond (1+skin/2) h_build."""
    n = x.shape[0]
    for i in range(n):
        d0 = x[i, 0] - x_build[i, 0]
        d1 = x[i, 1] - x_build[i, 1]
        d2 = x[i, 2] - x_build[i, 2]
        lim = 0.5 * skin * h_build[i]
        if d0 * d0 + d1 * d1 + d2 * d2 > lim * lim or h[i] > (1.0 + 0.5 * skin) * h_build[i]:
            return True
    return False


class NeighbourList:
    """Reusable neighbour list for N particles (buffers allocated once, grown when needed).

    Attributes after :meth:`build`: ``order`` (N,) int64 rank -> particle, ``start`` (N+1,) int64,
    ``nb`` (capacity,) int32 neighbour particle indices (CSR in rank order), ``n_pairs`` (ordered
    pairs stored), ``n_builds``.  ``skin`` is the relative Verlet skin (>= 0).
    """

    def __init__(self, n: int, dim: int, skin: float = 0.1, capacity_per_particle: int = 64):
        if dim not in (1, 2, 3):
            raise ValueError(f"dim={dim!r} is not allowed; dim must be 1, 2 or 3")
        if not (skin >= 0.0 and np.isfinite(skin)):
            raise ValueError(f"skin={skin!r} is not allowed; the Verlet skin must be a finite number >= 0")
        self.n, self.dim, self.skin = int(n), int(dim), float(skin)
        self.keys = np.zeros(n, np.int64)
        self.order = np.arange(n, dtype=np.int64)
        self.cell_key = np.zeros(n + 1, np.int64)
        self.cell_start = np.zeros(n + 1, np.int64)
        self.geom = np.zeros(8)
        self.counts = np.zeros(n, np.int64)
        self.start = np.zeros(n + 1, np.int64)
        self.nb = np.zeros(max(1, n * capacity_per_particle), np.int32)
        self.x_build = np.zeros((n, 3))
        self.h_build = np.zeros(n)
        self.n_pairs = 0
        self.n_builds = 0
        self.valid = False

    def build(self, x, h) -> None:
        """Build the list for positions x (N,3) cm and smoothing lengths h (N,) cm."""
        nc = build_cells(x, h, self.dim, self.skin, self.keys, self.order, self.cell_key,
                         self.cell_start, self.geom)
        count_pairs(x, h, self.dim, self.skin, self.order, self.cell_key, self.cell_start, nc,
                    self.geom, self.counts)
        tot = _prefix(self.counts, self.start)
        if tot > self.nb.shape[0]:
            self.nb = np.zeros(int(tot * 1.25) + 16, np.int32)
        fill_pairs(x, h, self.dim, self.skin, self.order, self.cell_key, self.cell_start, nc,
                   self.geom, self.start, self.nb)
        self.x_build[:] = x
        self.h_build[:] = h
        self.n_pairs = int(tot)
        self.n_builds += 1
        self.valid = True

    def update(self, x, h) -> bool:
        """Rebuild if the skin criterion is violated (or never built); return True if rebuilt."""
        if (not self.valid) or needs_rebuild(x, h, self.x_build, self.h_build, self.skin):
            self.build(x, h)
            return True
        return False

    def invalidate(self) -> None:
        """Force a rebuild at the next :meth:`update`."""
        self.valid = False

    def pairs(self):
        """(i, j) arrays of all stored ordered pairs (particle indices), for tests and analysis."""
        cnt = np.diff(self.start)
        i = np.repeat(self.order, cnt)
        return i, self.nb[: self.n_pairs].astype(np.int64)


def brute_force_pairs(x, h, factor=1.0):
    """Reference (O(N^2) memory-light) set of ordered pairs with r < factor (h_i + h_j)."""
    x = np.asarray(x, float)
    h = np.asarray(h, float)
    out_i, out_j = [], []
    for i in range(x.shape[0]):
        r = np.sqrt(((x - x[i]) ** 2).sum(axis=1))
        js = np.flatnonzero((r < factor * (h + h[i])) & (np.arange(x.shape[0]) != i))
        out_i.append(np.full(js.size, i))
        out_j.append(js)
    return np.concatenate(out_i), np.concatenate(out_j)
