"""Neighbour search by a cell list in rank space, with a Verlet skin.

Pairs: j is a neighbour of i (i != j) when |x_i - x_j| < h_i + h_j, i.e. inside the support 2 hbar
of the symmetrised kernel W(r, hbar), hbar = (h_i + h_j)/2.  The relation is symmetric, so pair
loops that sum over the list of i alone (gather, no write to j) are pairwise conservative.

Algorithm (Benz & Asphaug's "linked list in rank space"):
  1. cells of side  c = 2 h_max (1 + skin) / q over the used dimensions (q = ``cells_per_radius``,
     default 1; q = 2 scans 15.6 instead of 27 search-radius^3 but was measured 1.3x slower at
     1e5 particles: more binary searches, shorter runs); every particle gets an int64
     cell key (lexicographic in the cell indices);
  2. the particles are sorted by key (``order``: rank -> particle index);
  3. the occupied cells are the runs of equal keys; for each occupied cell the neighbouring
     cells are found by binary search in the sorted list of occupied keys (one search per
     column of cells, which is a contiguous run of ranks) (memory O(N) whatever
     the extent of the particle cloud: ejecta may fly far away);
  4. a pass over cells (parallel) counts the neighbours of each particle and stores them in a
     scratch table, which is compacted into a CSR list ``start[k]..start[k+1]`` of the
     neighbours of the particle of rank k (buffers reused between builds; the first build, or
     one that overflows the scratch width, counts first and fills in a second pass).
A pair is stored when r < (h_i + h_j)(1 + skin).  The list stays valid (it contains every pair
with r < h_i + h_j) as long as every particle has moved less than skin/2 h_i(build) and no h_i
has grown by more than a factor 1 + skin/2 since the build; :meth:`NeighbourList.update` checks
this and rebuilds only then.  skin = 0 gives the exact list (rebuilt whenever anything moved).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["NeighbourList", "build_cells", "count_pairs", "fill_pairs", "needs_rebuild", "brute_force_pairs"]

_MAXKEY = 2 ** 62


@njit(cache=True)
def build_cells(x, h, dim, skin, keys, order, cell_key, cell_start, geom, q=1, hcell=0.0):
    """Sort particles into cells.

    Inputs: x (N,3) cm, h (N,) cm, dim, skin.  Outputs written in place: keys (N,) int64 (sorted by
    rank on return), order (N,) int64 rank -> particle, cell_key/cell_start (N+1,) int64, geom (8,)
    f8 = [cell size, xmin0, xmin1, xmin2, n0, n1, n2, q]: cells of side 2 hcell (1 + skin) / q
    (hcell = h_max when <= 0), so that the neighbours of particles with h <= hcell lie within q
    cells in each direction.  Returns the number of occupied cells.
    """
    n = x.shape[0]
    hmax = 0.0
    for i in range(n):
        if h[i] > hmax:
            hmax = h[i]
    if hcell > 0.0:
        hmax = hcell
    c = 2.0 * hmax * (1.0 + skin) / q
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
    geom[7] = q
    return nc


@njit(cache=True, inline="always")
def _lower_bound(cell_key, nc, key):
    lo = 0
    hi = nc
    while lo < hi:
        mid = (lo + hi) >> 1
        if cell_key[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always")
def _neighbour_ranges(key, q, cell_key, cell_start, nc, geom, dim, rs, re):
    """Rank ranges [rs[.], re[.]) of the particles in the cells within q cells of cell c.

    Cells differing only in the last used index are consecutive keys, hence one binary search and
    one contiguous run of ranks per (a, b) column: 1, 2q+1 or (2q+1)^2 ranges in 1-, 2-, 3-D."""
    n0 = np.int64(geom[4])
    n1 = np.int64(geom[5])
    n2 = np.int64(geom[6])
    k2 = key % n2
    k1 = (key // n2) % n1
    k0 = key // (n1 * n2)
    m = 0
    if dim == 1:
        lo = k0 - q if k0 >= q else 0
        hi = k0 + q if k0 + q < n0 else n0 - 1
        f = _lower_bound(cell_key, nc, lo)
        g = _lower_bound(cell_key, nc, hi + 1)
        rs[0] = cell_start[f]
        re[0] = cell_start[g]
        return 1
    if dim == 2:
        for a in range(-q, q + 1):
            i0 = k0 + a
            if i0 < 0 or i0 >= n0:
                continue
            lo = k1 - q if k1 >= q else 0
            hi = k1 + q if k1 + q < n1 else n1 - 1
            f = _lower_bound(cell_key, nc, i0 * n1 + lo)
            g = _lower_bound(cell_key, nc, i0 * n1 + hi + 1)
            if g > f:
                rs[m] = cell_start[f]
                re[m] = cell_start[g]
                m += 1
        return m
    for a in range(-q, q + 1):
        i0 = k0 + a
        if i0 < 0 or i0 >= n0:
            continue
        for b in range(-q, q + 1):
            i1 = k1 + b
            if i1 < 0 or i1 >= n1:
                continue
            base = (i0 * n1 + i1) * n2
            lo = k2 - q if k2 >= q else 0
            hi = k2 + q if k2 + q < n2 else n2 - 1
            f = _lower_bound(cell_key, nc, base + lo)
            g = _lower_bound(cell_key, nc, base + hi + 1)
            if g > f:
                rs[m] = cell_start[f]
                re[m] = cell_start[g]
                m += 1
    return m


@njit(parallel=True, cache=True)
def count_fill_pairs(x, h, dim, skin, order, cell_key, cell_start, nc, geom, counts, tmp, big, nbig):
    """One pass: counts[k] = number of neighbours of rank k; the first tmp.shape[1] of them are
    written to tmp[k, :] (the caller falls back to count + fill when some count exceeds it)."""
    f2 = (1.0 + skin) ** 2
    cap = tmp.shape[1]
    for c in prange(nc):
        nq = 2 * np.int64(geom[7]) + 1
        rs = np.empty(nq * nq, dtype=np.int64)
        re = np.empty(nq * nq, dtype=np.int64)
        m = _neighbour_ranges(cell_key[c], np.int64(geom[7]), cell_key, cell_start, nc, geom, dim, rs, re)
        for k in range(cell_start[c], cell_start[c + 1]):
            i = order[k]
            if nbig > 0 and big[i]:
                counts[k] = 0
                continue
            xi0 = x[i, 0]
            xi1 = x[i, 1]
            xi2 = x[i, 2]
            hi = h[i]
            cnt = 0
            for q in range(m):
                for kk in range(rs[q], re[q]):
                    j = order[kk]
                    d0 = xi0 - x[j, 0]
                    d1 = xi1 - x[j, 1]
                    d2 = xi2 - x[j, 2]
                    r2 = d0 * d0 + d1 * d1 + d2 * d2
                    s = hi + h[j]
                    if r2 < s * s * f2 and j != i and not (nbig > 0 and big[j]):
                        if cnt < cap:
                            tmp[k, cnt] = j
                        cnt += 1
            counts[k] = cnt


@njit(parallel=True, cache=True)
def _compact(counts, start, tmp, nb):
    for k in prange(counts.shape[0]):
        s = start[k]
        for q in range(counts[k]):
            nb[s + q] = tmp[k, q]


@njit(parallel=True, cache=True)
def count_pairs(x, h, dim, skin, order, cell_key, cell_start, nc, geom, counts, big, nbig):
    """counts[k] = number of neighbours of the particle of rank k (r < (h_i+h_j)(1+skin))."""
    f2 = (1.0 + skin) ** 2
    for c in prange(nc):
        nq = 2 * np.int64(geom[7]) + 1
        rs = np.empty(nq * nq, dtype=np.int64)
        re = np.empty(nq * nq, dtype=np.int64)
        m = _neighbour_ranges(cell_key[c], np.int64(geom[7]), cell_key, cell_start, nc, geom, dim, rs, re)
        for k in range(cell_start[c], cell_start[c + 1]):
            i = order[k]
            if nbig > 0 and big[i]:
                counts[k] = 0
                continue
            xi0 = x[i, 0]
            xi1 = x[i, 1]
            xi2 = x[i, 2]
            hi = h[i]
            cnt = 0
            for q in range(m):
                for kk in range(rs[q], re[q]):
                    j = order[kk]
                    d0 = xi0 - x[j, 0]
                    d1 = xi1 - x[j, 1]
                    d2 = xi2 - x[j, 2]
                    r2 = d0 * d0 + d1 * d1 + d2 * d2
                    s = hi + h[j]
                    if r2 < s * s * f2 and j != i and not (nbig > 0 and big[j]):
                        cnt += 1
            counts[k] = cnt


@njit(parallel=True, cache=True)
def fill_pairs(x, h, dim, skin, order, cell_key, cell_start, nc, geom, start, nb, big, nbig):
    """Write the neighbour indices of rank k into nb[start[k]:start[k+1]] (same test as count)."""
    f2 = (1.0 + skin) ** 2
    for c in prange(nc):
        nq = 2 * np.int64(geom[7]) + 1
        rs = np.empty(nq * nq, dtype=np.int64)
        re = np.empty(nq * nq, dtype=np.int64)
        m = _neighbour_ranges(cell_key[c], np.int64(geom[7]), cell_key, cell_start, nc, geom, dim, rs, re)
        for k in range(cell_start[c], cell_start[c + 1]):
            i = order[k]
            if nbig > 0 and big[i]:
                continue
            xi0 = x[i, 0]
            xi1 = x[i, 1]
            xi2 = x[i, 2]
            hi = h[i]
            p = start[k]
            for q in range(m):
                for kk in range(rs[q], re[q]):
                    j = order[kk]
                    d0 = xi0 - x[j, 0]
                    d1 = xi1 - x[j, 1]
                    d2 = xi2 - x[j, 2]
                    r2 = d0 * d0 + d1 * d1 + d2 * d2
                    s = hi + h[j]
                    if r2 < s * s * f2 and j != i and not (nbig > 0 and big[j]):
                        nb[p] = j
                        p += 1


@njit(parallel=True, cache=True)
def big_pairs(x, h, dim, skin, keys, rank_of, cell_key, cell_start, order, nc, geom, big_idx, hmax,
              counts, start, nb, fill):
    """Neighbours of the "big" particles (h > the cell's h): each scans ceil((h_b + h_max)(1+skin)/c)
    cells in every direction.  fill=False: counts[t] for big particle t; fill=True: write them to
    nb[start[t]:start[t+1]]."""
    f2 = (1.0 + skin) ** 2
    c = geom[0]
    n0 = np.int64(geom[4])
    n1 = np.int64(geom[5])
    nbg = big_idx.shape[0]
    for t in prange(nbg):
        b = big_idx[t]
        q = np.int64(math.ceil((h[b] + hmax) * (1.0 + skin) / c))
        na = min(2 * q + 1, n0)
        nr = na if dim == 2 else (na * min(2 * q + 1, n1) if dim == 3 else 1)
        rs = np.empty(nr, dtype=np.int64)
        re = np.empty(nr, dtype=np.int64)
        m = _neighbour_ranges(keys[rank_of[b]], q, cell_key, cell_start, nc, geom, dim, rs, re)
        xb0 = x[b, 0]
        xb1 = x[b, 1]
        xb2 = x[b, 2]
        hb = h[b]
        cnt = 0
        p = start[t] if fill else 0
        for a in range(m):
            for kk in range(rs[a], re[a]):
                j = order[kk]
                d0 = xb0 - x[j, 0]
                d1 = xb1 - x[j, 1]
                d2 = xb2 - x[j, 2]
                r2 = d0 * d0 + d1 * d1 + d2 * d2
                sm = hb + h[j]
                if r2 < sm * sm * f2 and j != b:
                    if fill:
                        nb[p] = j
                        p += 1
                    cnt += 1
        if not fill:
            counts[t] = cnt


@njit(cache=True)
def _merge_counts(counts, big, big_idx, rank_of, bstart, bnb, extra, tot):
    """tot[k] = small-small count + big neighbours (reverse of the big lists); big ranks get their
    own list length.  extra (N,) is scratch."""
    n = counts.shape[0]
    for k in range(n):
        extra[k] = 0
    for t in range(big_idx.shape[0]):
        for q in range(bstart[t], bstart[t + 1]):
            j = bnb[q]
            if not big[j]:
                extra[rank_of[j]] += 1
    for k in range(n):
        tot[k] = counts[k] + extra[k]
    for t in range(big_idx.shape[0]):
        tot[rank_of[big_idx[t]]] = bstart[t + 1] - bstart[t]


@njit(cache=True)
def _merge_fill(counts, big, big_idx, rank_of, bstart, bnb, start, nb, off):
    """Write the big lists and their reverse entries into the CSR list (after the small-small part)."""
    n = counts.shape[0]
    for k in range(n):
        off[k] = 0
    for t in range(big_idx.shape[0]):
        b = big_idx[t]
        s0 = start[rank_of[b]]
        for q in range(bstart[t], bstart[t + 1]):
            j = bnb[q]
            nb[s0 + q - bstart[t]] = j
            if not big[j]:
                kj = rank_of[j]
                nb[start[kj] + counts[kj] + off[kj]] = b
                off[kj] += 1


@njit(cache=True)
def _ranks(order, rank_of):
    for k in range(order.shape[0]):
        rank_of[order[k]] = k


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
    pairs stored), ``n_builds``.  ``skin`` is the relative Verlet skin (>= 0).  ``single_pass``
    (default) keeps an (N, cap) int32 scratch table so that later builds visit the cells once.
    """

    def __init__(self, n: int, dim: int, skin: float = 0.1, capacity_per_particle: int = 64,
                 single_pass: bool = True, cells_per_radius: int = 1, big_particles: bool = True):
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
        self.single_pass = bool(single_pass)
        self.big_particles = bool(big_particles)
        self.big = np.zeros(n, np.bool_)
        self.rank_of = np.zeros(n, np.int64)
        self.extra = np.zeros(n, np.int64)
        self.tot = np.zeros(n, np.int64)
        self._no_big = np.zeros(0, np.int64)
        self._dummy_nb = np.zeros(1, np.int32)
        self.n_big = 0
        if cells_per_radius not in (1, 2, 3):
            raise ValueError(f"cells_per_radius={cells_per_radius!r} is not allowed; use 1, 2 or 3")
        self.cells_per_radius = int(cells_per_radius)
        self.tmp = None

    def build(self, x, h) -> None:
        """Build the list for positions x (N,3) cm and smoothing lengths h (N,) cm.

        Cells are sized for the particles with h <= h_cut; when h_max > 2 h_cut, where h_cut is
        the 99.5 % quantile of h (e.g. a few expanded particles at a free surface or in ejecta),
        the particles above h_cut are "big": they search ceil((h_b + h_max)(1+skin)/c) cells
        around them and are added to their small neighbours' lists (the relation stays symmetric
        and exact), so a few expanded particles no longer inflate every cell.  Small particles:
        one pass over the cells (count and store up to ``cap`` neighbours per particle in a
        scratch table, then compact into CSR); ``cap`` adapts to 1.25 x the largest count seen,
        and a build that overflows it redoes the fill with an exact count + fill."""
        n = self.n
        hmax = float(h.max())
        hcut = hmax
        if self.big_particles and n >= 200:
            kq = int(0.995 * (n - 1))
            hq = float(np.partition(h, kq)[kq])
            if hmax > 2.0 * hq:
                hcut = hq
        if hcut < hmax:
            np.greater(h, hcut, out=self.big)
            big_idx = np.flatnonzero(self.big).astype(np.int64)
        else:
            big_idx = self._no_big
        nbig = big_idx.shape[0]
        nc = build_cells(x, h, self.dim, self.skin, self.keys, self.order, self.cell_key,
                         self.cell_start, self.geom, self.cells_per_radius, hcut)
        small_counts = self.counts
        if self.tmp is not None:
            count_fill_pairs(x, h, self.dim, self.skin, self.order, self.cell_key, self.cell_start, nc,
                             self.geom, small_counts, self.tmp, self.big, nbig)
        else:
            count_pairs(x, h, self.dim, self.skin, self.order, self.cell_key, self.cell_start, nc,
                        self.geom, small_counts, self.big, nbig)
        if nbig:
            _ranks(self.order, self.rank_of)
            bcounts = np.zeros(nbig, np.int64)
            bstart = np.zeros(nbig + 1, np.int64)
            big_pairs(x, h, self.dim, self.skin, self.keys, self.rank_of, self.cell_key, self.cell_start,
                      self.order, nc, self.geom, big_idx, hmax, bcounts, bstart, self._dummy_nb, False)
            btot = _prefix(bcounts, bstart)
            bnb = np.zeros(max(btot, 1), np.int32)
            big_pairs(x, h, self.dim, self.skin, self.keys, self.rank_of, self.cell_key, self.cell_start,
                      self.order, nc, self.geom, big_idx, hmax, bcounts, bstart, bnb, True)
            _merge_counts(small_counts, self.big, big_idx, self.rank_of, bstart, bnb, self.extra, self.tot)
            tot = _prefix(self.tot, self.start)
        else:
            tot = _prefix(small_counts, self.start)
        if tot > self.nb.shape[0]:
            self.nb = np.zeros(int(tot * 1.25) + 16, np.int32)
        cmax = int(small_counts.max()) if n else 0
        if self.tmp is not None and cmax <= self.tmp.shape[1]:
            _compact(small_counts, self.start, self.tmp, self.nb)
        else:
            fill_pairs(x, h, self.dim, self.skin, self.order, self.cell_key, self.cell_start, nc,
                       self.geom, self.start, self.nb, self.big, nbig)
            if self.single_pass:
                self.tmp = np.zeros((n, int(1.25 * cmax) + 8), np.int32)
        if nbig:
            _merge_fill(small_counts, self.big, big_idx, self.rank_of, bstart, bnb, self.start, self.nb,
                        self.extra)
            self.big[:] = False
        self.n_big = int(nbig)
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
