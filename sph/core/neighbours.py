"""Neighbour search by a cell list in rank space, with a Verlet skin.

Pairs: j is a neighbour of i (i != j) when |x_i - x_j| < h_i + h_j, i.e. inside the support 2 hbar
of the symmetrised kernel W(r, hbar), hbar = (h_i + h_j)/2.  The relation is symmetric, so pair
loops that sum over the list of i alone (gather, no write to j) are pairwise conservative.
A pair is stored when r < (h_i + h_j)(1 + skin) at the build.  The list stays valid (it contains
every pair with r < h_i + h_j) as long as every particle's displacement since the build plus the
growth of its h stays within its share of the skin:
    |x_i - x_i(build)| + h_i - h_i(build) <= skin h_i(build)      for every i.
Why: a pair absent from the list had r >= (1 + s)(h_i + h_j) at the build; its distance has since
shrunk by at most the two displacements, so it is still >= (1 + s)(h_i + h_j) - |dx_i| - |dx_j| >=
h_i(now) + h_j(now).  A shrinking h (compression) leaves room for motion; the usual split of the
skin into a fixed half for motion and a half for growth rebuilt about twice as often in impacts,
where the list is rebuilt because the projectile and the shocked material move.
:meth:`NeighbourList.update` checks this and rebuilds only then.  skin = 0 gives the exact list (rebuilt whenever anything moved).

Algorithm (Benz & Asphaug's "linked list in rank space"):
  1. cells of side  c = 2 h_cell (1 + skin) / q over the used dimensions (q = ``cells_per_radius``,
     default 1; q = 2 scans 15.6 instead of 27 search-radius^3 but was measured 1.3x slower at
     1e5 particles: more binary searches, shorter runs); every particle gets an int64 cell key
     (lexicographic in the cell indices, so that the cells of one column - all indices but the
     last used one fixed - are consecutive keys);
  2. the particles are sorted by key with a stable LSD radix sort (11-bit digits, as many passes
     as the largest key needs, preallocated ping-pong buffers; ``order``: rank -> particle, equal
     keys in increasing particle index, so the list depends on the cells only); (x, y, z, h) are
     copied in rank order for the scan (the particles' own arrays are never reordered: measured
     1.5x faster rebuilds at 1e5 particles stored in random order, 1.2x in lattice order);
  3. the occupied cells are the runs of equal keys; the neighbouring cells of a cell are found by
     binary search in the sorted occupied keys, one search per column, which is a contiguous run
     of ranks (memory O(N) whatever the extent of the particle cloud: ejecta may fly far away);
  4. one scan kernel (:func:`_scan_ranks`) tests the candidate pairs of a run of ranks (columns
     out of a particle's reach skipped) and writes the neighbours of rank k into ``out[base[k] : base[k] + cap[k]]``, counting all of them.
     Every pass is that kernel: "count only" is cap = 0, "exact fill" is base = CSR start and
     cap = count, and the normal rebuild is a single scan into a table whose per-particle room
     is planned from that particle's count at the previous build (count + count/8 + 4, with a
     global head room of 1/8 of the previous total), compacted in place into the CSR list
     ``nb[start[k]:start[k+1]]``; the rare particle that outgrew its room is rescanned alone into
     its CSR slot.  The first build (nothing to plan from) counts, then fills.
Buffers are allocated once and grown geometrically (x 1.25) only when a build needs more room, so
a rebuild allocates nothing after the first few (``tests/sph/test_core_neighbours.py`` asserts
it with tracemalloc and the buffers' addresses).

Half lists (``half=True``).  A pair is stored once, in the list of its lower rank: the scan of
rank k tests only the candidates kk > k, which halves the distance tests and the writes of a
build (cells after k's own cell in key order hold only higher ranks, so whole columns drop out)
and the list the symmetric pair loop reads (it visits each pair once anyway).  A big particle's
list holds all its small neighbours and the big ones of higher rank; small lists hold no big
particle.  ``degree`` counts both halves (a particle with an empty half list may have neighbours
of lower rank).  Gather loops (density summation, the velocity-gradient reconstruction) need
full lists.

"Big" particles.  When h_max > 2 h_99.5% (a few expanded particles at a free surface or in
ejecta) the cells are sized for h_cut = h_99.5% and the particles with h > h_cut are "big": they
leave the cell scan (as i and as j), each scans ceil((h_b + h_max)(1 + skin)/c) cells around it
into a side buffer, and is then inserted into its small neighbours' lists (the relation stays
symmetric and exact), so a few expanded particles do not inflate every cell.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["NeighbourList", "needs_rebuild", "needs_rebuild_shares", "radix_sort", "kth_smallest", "brute_force_pairs"]

_MAXKEY = 2.0 ** 62          # largest number of cells of a grid (int64 keys)
_RADIX_BITS = 11
_RADIX = 1 << _RADIX_BITS
_GROW = 1.25                 # geometric growth factor of the buffers


# ------------------------------------------------------------------------------ cells and sort
@njit(cache=True)
def _cell_keys(x, dim, c0, keys, geom, q):
    """Cell key of every particle for cells of side c0 cm (enlarged x2 until the grid has fewer
    than 2^62 cells).  Writes keys (N,) int64 and geom (8,) = [cell side (cm), xmin0, xmin1, xmin2
    (cm), n0, n1, n2, q]; returns the largest key."""
    n = x.shape[0]
    lo0 = hi0 = x[0, 0]
    lo1 = hi1 = x[0, 1] if dim >= 2 else 0.0
    lo2 = hi2 = x[0, 2] if dim >= 3 else 0.0
    for i in range(n):
        lo0 = min(lo0, x[i, 0])
        hi0 = max(hi0, x[i, 0])
        if dim >= 2:
            lo1 = min(lo1, x[i, 1])
            hi1 = max(hi1, x[i, 1])
        if dim >= 3:
            lo2 = min(lo2, x[i, 2])
            hi2 = max(hi2, x[i, 2])
    c = c0
    while True:        # cell counts as floats first: a huge extent must not overflow the int cast
        f0 = math.floor((hi0 - lo0) / c) + 1.0
        f1 = math.floor((hi1 - lo1) / c) + 1.0
        f2 = math.floor((hi2 - lo2) / c) + 1.0
        if f0 * f1 * f2 < _MAXKEY:
            break
        c *= 2.0
    n0 = np.int64(f0)
    n1 = np.int64(f1)
    n2 = np.int64(f2)
    kmax = np.int64(0)
    for i in range(n):
        k0 = min(np.int64((x[i, 0] - lo0) / c), n0 - 1)
        k1 = min(np.int64((x[i, 1] - lo1) / c), n1 - 1) if dim >= 2 else 0
        k2 = min(np.int64((x[i, 2] - lo2) / c), n2 - 1) if dim >= 3 else 0
        key = (k0 * n1 + k1) * n2 + k2
        keys[i] = key
        kmax = max(kmax, key)
    geom[0] = c
    geom[1] = lo0
    geom[2] = lo1
    geom[3] = lo2
    geom[4] = n0
    geom[5] = n1
    geom[6] = n2
    geom[7] = q
    return kmax


@njit(cache=True)
def radix_sort(keys, order, keys2, order2, hist, kmax):
    """Stable LSD radix sort of keys (N,) int64 >= 0, in place: on return keys is sorted and
    order[k] is the original index of the k-th smallest key (equal keys by increasing index).
    keys2, order2 (N,) int64 and hist (2^11,) int64 are scratch; kmax >= max(keys) sets the
    number of 11-bit passes (a pass whose digit is the same for all keys is skipped)."""
    n = keys.shape[0]
    for i in range(n):
        order[i] = i
    sk, so, dk, do = keys, order, keys2, order2
    swapped = False
    mask = np.int64(_RADIX - 1)
    shift = 0
    while shift < 63 and (kmax >> shift) > 0:
        for b in range(_RADIX):
            hist[b] = 0
        for i in range(n):
            hist[(sk[i] >> shift) & mask] += 1
        if n == 0 or hist[(sk[0] >> shift) & mask] == n:
            shift += _RADIX_BITS
            continue
        s = np.int64(0)
        for b in range(_RADIX):
            t = hist[b]
            hist[b] = s
            s += t
        for i in range(n):
            d = (sk[i] >> shift) & mask
            p = hist[d]
            dk[p] = sk[i]
            do[p] = so[i]
            hist[d] = p + 1
        sk, so, dk, do = dk, do, sk, so
        swapped = not swapped
        shift += _RADIX_BITS
    if swapped:
        for i in range(n):
            keys[i] = keys2[i]
            order[i] = order2[i]


@njit(cache=True)
def _cell_runs(keys, cell_key, cell_start):
    """Occupied cells = runs of equal sorted keys: cell_key[c], ranks cell_start[c]..cell_start[c+1].
    Returns the number of occupied cells."""
    n = keys.shape[0]
    nc = 0
    for k in range(n):
        if k == 0 or keys[k] != keys[k - 1]:
            cell_key[nc] = keys[k]
            cell_start[nc] = k
            nc += 1
    cell_start[nc] = n
    return nc


@njit(cache=True)
def kth_smallest(a, k):
    """The k-th smallest element of a (0-based), by Hoare's selection in place (a is permuted)."""
    lo = 0
    hi = a.shape[0] - 1
    while lo < hi:
        mid = (lo + hi) >> 1
        x0, x1, x2 = a[lo], a[mid], a[hi]                      # median-of-three pivot
        p = max(min(x0, x1), min(max(x0, x1), x2))
        i = lo
        j = hi
        while i <= j:
            while a[i] < p:
                i += 1
            while a[j] > p:
                j -= 1
            if i <= j:
                t = a[i]
                a[i] = a[j]
                a[j] = t
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return a[k]
    return a[k]


@njit(cache=True)
def _classify(h, use_big, scratch, big, big_idx):
    """h_max, h_min, the cell smoothing length h_cut and the big particles.

    With use_big and h_max > 2 h_q (h_q the int(0.995 (N-1))-th smallest h, found in scratch),
    h_cut = h_q and big[i] = h_i > h_cut, big_idx[:nbig] their indices; otherwise h_cut = h_max
    and no particle is big.  Returns (h_max, h_min, h_cut, nbig)."""
    n = h.shape[0]
    hmax = h[0]
    hmin = h[0]
    for i in range(n):
        hmax = max(hmax, h[i])
        hmin = min(hmin, h[i])
    hcut = hmax
    if use_big and hmax > 2.0 * hmin:
        for i in range(n):
            scratch[i] = h[i]
        hq = kth_smallest(scratch, int(0.995 * (n - 1)))
        if hmax > 2.0 * hq:
            hcut = hq
    nbig = 0
    for i in range(n):
        b = h[i] > hcut
        big[i] = b
        if b:
            big_idx[nbig] = i
            nbig += 1
    return hmax, hmin, hcut, nbig


# ------------------------------------------------------------------------------ the scan kernel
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


@njit(cache=True)
def _scan_ranks(k0, k1, s0, key, q, hreach, xr, bigr, order, dim, skin, cell_key, cell_start, nc,
                geom, skip_big, half, cnt, base, cap, out):
    """THE pair test: the neighbours of the particles of ranks k0..k1-1 (all in the cell with
    key ``key``) among the particles of the cells within q cells in every used direction.

    xr (N, 4) holds (x, y, z, h) in rank order (cm), bigr the big flags in rank order.  j =
    order[kk] is a neighbour of i = order[k] when |x_i - x_j|^2 < (h_i + h_j)^2 (1 + skin)^2 and
    kk != k; with skip_big, big i have no neighbours and big j are skipped.  Every j that can pass
    has h_j <= hreach (cm), so its distance is below R_i = (h_i + hreach)(1 + skin) along every
    axis.  For rank k the slot s = s0 + k - k0 receives cnt[s] = the number of neighbours, the
    first cap[s] of which are written to out[base[s]:], in order of column, then of rank.
    With ``half`` only the candidates kk > k are kept (each pair once, in the list of its lower
    rank), except that a big i keeps every small j (small lists hold no big particle then).

    Cells are indexed (A, B, C) with C the last used dimension (3-D: (k0, k1, k2); 2-D: (0, k0,
    k1); 1-D: (0, 0, k0)), key = (A nB + B) nC + C: the cells C-q..C+q of a column (A, B) are
    consecutive keys, i.e. one binary search and one contiguous run of ranks per column.  A
    column whose cross-section is farther than R_i from particle i is skipped (in 3-D the four
    corner columns are out of reach for 1 - pi/4 of the particles even with uniform h; wide
    searches skip the far columns before their binary search).  Restricting each particle to the
    part of a column within R_i along C (cells sorted by that coordinate, two binary searches) was
    measured no faster at 1e5 particles and would make the order inside a list depend on the
    positions, not only on the cells."""
    f2 = (1.0 + skin) ** 2
    c = geom[0]
    nA = np.int64(geom[4]) if dim == 3 else np.int64(1)
    nB = np.int64(geom[4 + dim - 2]) if dim >= 2 else np.int64(1)
    nC = np.int64(geom[4 + dim - 1])
    axA = 0
    axB = dim - 2 if dim >= 2 else 0
    loA = geom[1 + axA]
    loB = geom[1 + axB]
    # slack for the rounding of the cell boundaries lo + i c (cm)
    mA = 1e-14 * (abs(loA) + nA * c)
    mB = 1e-14 * (abs(loB) + nB * c)
    qA = q if dim == 3 else np.int64(0)
    qB = q if dim >= 2 else np.int64(0)
    iC = key % nC
    iB = (key // nC) % nB
    iA = key // (nC * nB)
    lo = iC - q if iC >= q else 0
    hi = iC + q if iC + q < nC else nC - 1
    hcell = 0.0
    for k in range(k0, k1):
        cnt[s0 + k - k0] = 0
        hcell = max(hcell, xr[k, 3])
    rcell = (hcell + hreach) * (1.0 + skin) * (1.0 + 1e-12)   # reach of the cell's particles (cm)
    for ia in range(max(iA - qA, 0), min(iA + qA, nA - 1) + 1):
        gA = max((abs(ia - iA) - 1) * c - mA, 0.0)      # gap between the cell and the column (cm)
        for ib in range(max(iB - qB, 0), min(iB + qB, nB - 1) + 1):
            gB = max((abs(ib - iB) - 1) * c - mB, 0.0)
            if gA * gA + gB * gB >= rcell * rcell:
                continue
            col = (ia * nB + ib) * nC
            f = _lower_bound(cell_key, nc, col + lo)
            g = _lower_bound(cell_key, nc, col + hi + 1)
            if g == f:
                continue
            rs = cell_start[f]
            re = cell_start[g]
            a0 = loA + ia * c
            b0 = loB + ib * c
            for k in range(k0, k1):
                if skip_big and bigr[k]:
                    continue
                xi0 = xr[k, 0]
                xi1 = xr[k, 1]
                xi2 = xr[k, 2]
                hi_ = xr[k, 3]
                rr = (hi_ + hreach) * (1.0 + skin) * (1.0 + 1e-12)
                dp2 = 0.0
                if dim == 3 and ia != iA:
                    u = xr[k, axA]
                    d = (a0 - u if u < a0 else u - (a0 + c)) - mA
                    if d > 0.0:
                        dp2 += d * d
                if dim >= 2 and ib != iB:
                    u = xr[k, axB]
                    d = (b0 - u if u < b0 else u - (b0 + c)) - mB
                    if d > 0.0:
                        dp2 += d * d
                if dp2 >= rr * rr:
                    continue
                s = s0 + k - k0
                cc = cnt[s]
                cp = cap[s]
                o = base[s]
                bigk = bigr[k]
                kfirst = rs if (bigk or not half) else max(rs, k + 1)
                for kk in range(kfirst, re):
                    d0 = xi0 - xr[kk, 0]
                    d1 = xi1 - xr[kk, 1]
                    d2 = xi2 - xr[kk, 2]
                    r2 = d0 * d0 + d1 * d1 + d2 * d2
                    sm = hi_ + xr[kk, 3]
                    if half and bigk and kk < k and bigr[kk]:   # big-big pair: in the lower rank's list
                        continue
                    if r2 < sm * sm * f2 and kk != k and not (skip_big and bigr[kk]):
                        if cc < cp:
                            out[o + cc] = order[kk]
                        cc += 1
                cnt[s] = cc


@njit(cache=True)
def _rank_copies(x, h, big, order, xr, bigr):
    """xr[k] = (x, y, z, h) and bigr[k] = big of particle order[k]: the scan reads its candidates
    contiguously in rank order whatever the order of the particles' own arrays."""
    for k in range(order.shape[0]):
        i = order[k]
        xr[k, 0] = x[i, 0]
        xr[k, 1] = x[i, 1]
        xr[k, 2] = x[i, 2]
        xr[k, 3] = h[i]
        bigr[k] = big[i]


@njit(parallel=True, cache=True)
def _scan_cells(hreach, xr, bigr, order, dim, skin, cell_key, cell_start, nc, geom, skip_big, half, cnt,
                base, cap, out):
    """:func:`_scan_ranks` for every occupied cell (parallel over cells); slot = rank."""
    q = np.int64(geom[7])
    for c in prange(nc):
        _scan_ranks(cell_start[c], cell_start[c + 1], cell_start[c], cell_key[c], q, hreach, xr, bigr,
                    order, dim, skin, cell_key, cell_start, nc, geom, skip_big, half, cnt, base, cap, out)


@njit(parallel=True, cache=True)
def _scan_each(ranks, slots, m, keys, wide, hreach, xr, bigr, order, dim, skin, cell_key, cell_start,
               nc, geom, skip_big, half, cnt, base, cap, out):
    """:func:`_scan_ranks` for single ranks ranks[:m] into slots slots[:m] (parallel).  wide: the
    search reaches ceil((h_i + hreach)(1 + skin)/c) cells (big particles), else geom[7] cells."""
    for t in prange(m):
        k = ranks[t]
        q = np.int64(geom[7])
        if wide:
            q = np.int64(math.ceil((xr[k, 3] + hreach) * (1.0 + skin) / geom[0]))
        _scan_ranks(k, k + 1, slots[t], keys[k], q, hreach, xr, bigr, order, dim, skin, cell_key,
                    cell_start, nc, geom, skip_big, half, cnt, base, cap, out)


# ------------------------------------------------------------------------------ planning and CSR
@njit(cache=True)
def _plan(idx, m, prev, head, cap, base):
    """Room for slot t < m (particle idx[t]): cap[t] = c + c/8 + 4, c = prev[idx[t]] (the particle's
    list length at the last build; prev < 0: no estimate, cap = 0); base[:m+1] = head + exclusive
    prefix sum.  Returns the table size base[m]."""
    s = head
    for t in range(m):
        c = prev[idx[t]]
        cp = c + (c >> 3) + 4 if c >= 0 else 0
        cap[t] = cp
        base[t] = s
        s += cp
    base[m] = s
    return s


@njit(cache=True)
def _overflowed(cnt, cap, base, m, end, ranks, slots):
    """Items t < m whose slot s = slots[t] has cnt[s] > cap[s] get a new exact region at the end
    (base[s] = end, cap[s] = cnt[s], end += cnt[s]); ranks[:m], slots[:m] are compacted to them.
    Returns (their number, new end)."""
    r = 0
    for t in range(m):
        s = slots[t]
        if cnt[s] > cap[s]:
            base[s] = end
            cap[s] = cnt[s]
            end += cnt[s]
            ranks[r] = ranks[t]
            slots[r] = s
            r += 1
    return r, end


@njit(cache=True)
def _totals(counts, big, big_idx, nbig, rank_of, bbase, bcnt, bnb, half, tot, start):
    """tot[k] = small-small count + number of big particles listing rank k (none with half lists);
    a big particle's rank gets its own list length; start = exclusive prefix sum (CSR).  Returns start[N]."""
    n = counts.shape[0]
    for k in range(n):
        tot[k] = counts[k]
    for t in range(nbig):
        for q in range(bbase[t], bbase[t] + bcnt[t]):
            j = bnb[q]
            if not big[j] and not half:
                tot[rank_of[j]] += 1
        tot[rank_of[big_idx[t]]] = bcnt[t]
    start[0] = 0
    for k in range(n):
        start[k + 1] = start[k] + tot[k]
    return start[n]


@njit(cache=True)
def _compact(counts, cap, base, start, src, dst, inplace, over):
    """Move the small-small lists from the table src[base[k]:] to the CSR dst[start[k]:].

    In place (src is dst) this is safe when start[k] <= base[k] for every k (each list moves
    left and ends before the next table region starts); if not, returns -1 and touches nothing.
    Ranks that outgrew their room (counts > cap) are skipped and listed in over with base = start,
    cap = counts, ready for an exact rescan.  Returns their number."""
    n = counts.shape[0]
    if inplace:
        for k in range(n):
            if start[k] > base[k]:
                return -1
    m = 0
    for k in range(n):
        c = counts[k]
        if c > cap[k]:
            over[m] = k
            m += 1
            base[k] = start[k]
            cap[k] = c
        else:
            s = base[k]
            d = start[k]
            for q in range(c):
                dst[d + q] = src[s + q]
    return m


@njit(cache=True)
def _exact_plan(counts, start, cap, base):
    """Exact fill: base = start, cap = counts."""
    for k in range(counts.shape[0]):
        base[k] = start[k]
        cap[k] = counts[k]


@njit(cache=True)
def _merge_big(counts, big, big_idx, nbig, rank_of, bbase, bcnt, bnb, half, start, nb, off):
    """Copy the big lists to their CSR ranges and (full lists) append each big particle to the lists
    of its small neighbours (after their small-small part).  off (N,) is scratch."""
    n = counts.shape[0]
    for k in range(n):
        off[k] = counts[k]
    for t in range(nbig):
        b = big_idx[t]
        s0 = start[rank_of[b]]
        for q in range(bcnt[t]):
            j = bnb[bbase[t] + q]
            nb[s0 + q] = j
            if not big[j] and not half:
                kj = rank_of[j]
                nb[start[kj] + off[kj]] = b
                off[kj] += 1


@njit(cache=True)
def _ranks(order, rank_of, big_idx, nbig, ranks, slots):
    """rank_of[order[k]] = k; ranks[t], slots[t] = rank of big particle t, t."""
    for k in range(order.shape[0]):
        rank_of[order[k]] = k
    for t in range(nbig):
        ranks[t] = rank_of[big_idx[t]]
        slots[t] = t


@njit(cache=True)
def _degrees(order, start, nb, rank_of, deg):
    """deg[k] = number of neighbours of rank k (both ends of every stored pair of a half list)."""
    n = order.shape[0]
    for k in range(n):
        rank_of[order[k]] = k
        deg[k] = start[k + 1] - start[k]
    for k in range(n):
        for q in range(start[k], start[k + 1]):
            deg[rank_of[nb[q]]] += 1


@njit(cache=True)
def _remember(order, tot, prev):
    """prev[particle] = its list length, the estimate for the next build."""
    for k in range(order.shape[0]):
        prev[order[k]] = tot[k]


@njit(cache=True, inline="always")
def _outgrew_share(x, h, x_build, h_build, i, share):
    """True when particle i's displacement since the build plus the growth of its h exceeds
    share (cm), its part of the skin (module docstring)."""
    d0 = x[i, 0] - x_build[i, 0]
    d1 = x[i, 1] - x_build[i, 1]
    d2 = x[i, 2] - x_build[i, 2]
    room = share - (h[i] - h_build[i])      # what motion may use of the share
    return room < 0.0 or d0 * d0 + d1 * d1 + d2 * d2 > room * room


@njit(cache=True)
def needs_rebuild(x, h, x_build, h_build, skin):
    """True when some particle's displacement since the build plus the growth of its h exceeds
    skin h_build (its share of the skin, see the module docstring)."""
    for i in range(x.shape[0]):
        if _outgrew_share(x, h, x_build, h_build, i, skin * h_build[i]):
            return True
    return False


@njit(cache=True)
def needs_rebuild_shares(x, h, x_build, h_build, share):
    """:func:`needs_rebuild` with a per-particle share (cm) of the skin, share >= skin h_build
    (the isolated particles' wider limits, sph.core.integrate)."""
    for i in range(x.shape[0]):
        if _outgrew_share(x, h, x_build, h_build, i, share[i]):
            return True
    return False


@njit(cache=True)
def _copy_state(x, h, x_build, h_build):
    for i in range(x.shape[0]):
        for d in range(3):
            x_build[i, d] = x[i, d]
        h_build[i] = h[i]


def _grown(buf, need, keep=0):
    """buf if it holds need elements, else a new buffer of ceil(1.25 need) + 16 with buf[:keep]."""
    if need <= buf.shape[0]:
        return buf
    new = np.empty(int(_GROW * need) + 16, buf.dtype)
    new[:keep] = buf[:keep]
    return new


class NeighbourList:
    """Reusable neighbour list for N particles (buffers allocated once, grown only when needed).

    Attributes after :meth:`build`: ``order`` (N,) int64 rank -> particle, ``start`` (N+1,) int64,
    ``nb`` (capacity,) int32 neighbour particle indices (CSR in rank order: the neighbours of
    particle order[k] are nb[start[k]:start[k+1]]), ``n_pairs`` (entries stored: ordered pairs, or with
    ``half`` each pair once), ``degree`` (N,) (the number of neighbours of rank k, both halves),
    ``n_builds``, ``n_big`` (big particles), ``n_rescanned`` (particles that outgrew their planned
    room at the last build and were rescanned alone), ``n_refills`` (builds that needed a second
    full scan: the first one, and any whose plan ran out of head room).  ``skin`` is the relative
    Verlet skin (>= 0); ``capacity_per_particle`` sizes the first neighbour buffer;
    ``cells_per_radius`` (1, 2 or 3) divides the cell side; ``big_particles`` enables the search
    of the few expanded particles (module docstring); ``half`` stores each pair once (module
    docstring), for the symmetric pair loops only.
    """

    def __init__(self, n: int, dim: int, skin: float = 0.1, capacity_per_particle: int = 64,
                 cells_per_radius: int = 1, big_particles: bool = True, half: bool = False):
        if not (isinstance(n, (int, np.integer)) and n >= 1):
            raise ValueError(f"n={n!r} is not allowed; the number of particles must be an integer >= 1")
        if dim not in (1, 2, 3):
            raise ValueError(f"dim={dim!r} is not allowed; dim must be 1, 2 or 3")
        if not (skin >= 0.0 and np.isfinite(skin)):
            raise ValueError(f"skin={skin!r} is not allowed; the Verlet skin must be a finite number >= 0")
        if cells_per_radius not in (1, 2, 3):
            raise ValueError(f"cells_per_radius={cells_per_radius!r} is not allowed; use 1, 2 or 3")
        if not (isinstance(capacity_per_particle, (int, np.integer)) and capacity_per_particle >= 0):
            raise ValueError(f"capacity_per_particle={capacity_per_particle!r} is not allowed; "
                             "use an integer >= 0")
        if not isinstance(half, (bool, np.bool_)):
            raise ValueError(f"half={half!r} is not allowed; it must be a bool")
        n = int(n)
        self.n, self.dim, self.skin = n, int(dim), float(skin)
        self.half = bool(half)
        self.cells_per_radius = int(cells_per_radius)
        self.big_particles = bool(big_particles)
        i8 = np.int64
        # cells and sort
        self.keys = np.zeros(n, i8)
        self.order = np.arange(n, dtype=i8)
        self._keys2 = np.zeros(n, i8)
        self._order2 = np.zeros(n, i8)
        self._hist = np.zeros(_RADIX, i8)
        self.cell_key = np.zeros(n + 1, i8)
        self.cell_start = np.zeros(n + 1, i8)
        self.geom = np.zeros(8)
        # CSR list and its plan
        self.counts = np.zeros(n, i8)         # small-small neighbours of rank k
        self.tot = np.zeros(n, i8)            # list length of rank k
        self.start = np.zeros(n + 1, i8)
        self._cap = np.zeros(n, i8)
        self._base = np.zeros(n + 1, i8)
        self._over = np.zeros(n, i8)
        self._prev = np.full(n, -1, i8)       # list length of each particle at the last build
        self.nb = np.zeros(max(1, n * int(capacity_per_particle)), np.int32)
        # big particles
        self.big = np.zeros(n, np.bool_)
        self._big_idx = np.zeros(n, i8)
        self._hscr = np.zeros(n)
        self.rank_of = np.zeros(n, i8)
        self._bcnt = np.zeros(n, i8)
        self._bcap = np.zeros(n, i8)
        self._bbase = np.zeros(n + 1, i8)
        self._branks = np.zeros(n, i8)
        self._bslots = np.zeros(n, i8)
        self._bnb = np.zeros(16, np.int32)
        self._xr = np.zeros((n, 4))            # (x, y, z, h) in rank order
        self._bigr = np.zeros(n, np.bool_)
        self._off = np.zeros(n, i8)
        self.degree = self.tot if not self.half else np.zeros(n, i8)   # neighbours of rank k
        # state at the last build
        self.x_build = np.zeros((n, 3))
        self.h_build = np.zeros(n)
        self.n_pairs = 0
        self.n_builds = 0
        self.n_big = 0
        self.n_rescanned = 0
        self.n_refills = 0
        self.valid = False

    def _check(self, x, h):
        if not (isinstance(x, np.ndarray) and x.shape == (self.n, 3) and x.dtype == np.float64):
            raise ValueError(f"x has shape {getattr(x, 'shape', None)} and dtype "
                             f"{getattr(x, 'dtype', None)}; a float64 array of shape ({self.n}, 3) is required")
        if not (isinstance(h, np.ndarray) and h.shape == (self.n,) and h.dtype == np.float64):
            raise ValueError(f"h has shape {getattr(h, 'shape', None)} and dtype "
                             f"{getattr(h, 'dtype', None)}; a float64 array of shape ({self.n},) is required")

    def build(self, x, h) -> None:
        """Build the list for positions x (N,3) cm and smoothing lengths h (N,) cm (> 0, finite).

        Steps (module docstring): classify big particles, cell keys, radix sort, occupied cells;
        one scan of the cells into the table planned from the last build (count + fill on the
        first build); big particles' wide scans; CSR totals; in-place compaction; rescan of the
        particles that outgrew their room; insertion of the big particles."""
        self._check(x, h)
        dim, skin, half = self.dim, self.skin, self.half
        hmax, hmin, hcut, nbig = _classify(h, self.big_particles and self.n >= 200, self._hscr,
                                           self.big, self._big_idx)
        if not (hmin > 0.0 and math.isfinite(hmax)):
            raise ValueError(f"smoothing lengths in [{hmin!r}, {hmax!r}] cm are not allowed; every h "
                             "must be finite and > 0")
        kmax = _cell_keys(x, dim, 2.0 * hcut * (1.0 + skin) / self.cells_per_radius, self.keys,
                          self.geom, self.cells_per_radius)
        radix_sort(self.keys, self.order, self._keys2, self._order2, self._hist, kmax)
        nc = _cell_runs(self.keys, self.cell_key, self.cell_start)
        order, big = self.order, self.big
        _rank_copies(x, h, big, order, self._xr, self._bigr)
        data = (self._xr, self._bigr, order, dim, skin, self.cell_key, self.cell_start, nc, self.geom)
        small = (hcut,) + data + (nbig > 0, half)
        # 1. small particles: one scan into the planned table (first build: cap = 0, count only)
        planned = self.n_builds > 0
        head = self.n_pairs >> 3 if planned else 0
        need = _plan(order, self.n, self._prev, head, self._cap, self._base)
        self.nb = _grown(self.nb, need)
        _scan_cells(*small, self.counts, self._base, self._cap, self.nb)
        # 2. big particles: their own wide scans (planned the same way, overflow rescanned)
        bnb = self._bnb
        if nbig:
            _ranks(order, self.rank_of, self._big_idx, nbig, self._branks, self._bslots)
            m = nbig
            end = _plan(self._big_idx, nbig, self._prev, 0, self._bcap, self._bbase)
            bnb = _grown(bnb, end)
            while m:
                _scan_each(self._branks, self._bslots, m, self.keys, True, hmax, *data, False, half,
                           self._bcnt, self._bbase, self._bcap, bnb)
                keep = end
                m, end = _overflowed(self._bcnt, self._bcap, self._bbase, m, end, self._branks,
                                     self._bslots)
                bnb = _grown(bnb, end, keep)
            self._bnb = bnb
        # 3. CSR totals, compaction of the table, exact rescans
        total = _totals(self.counts, big, self._big_idx, nbig, self.rank_of, self._bbase, self._bcnt,
                        bnb, half, self.tot, self.start)
        src = self.nb
        self.nb = _grown(self.nb, total)
        m = -1
        if planned:
            m = _compact(self.counts, self._cap, self._base, self.start, src, self.nb, self.nb is src,
                         self._over)
        if m < 0 or m > self.n // 4:   # first build, plan out of head room or mostly outgrown:
            # exact second scan of the cells (cheaper than many single-rank rescans)
            _exact_plan(self.counts, self.start, self._cap, self._base)
            _scan_cells(*small, self.counts, self._base, self._cap, self.nb)
            self.n_refills += 1
            m = 0
        elif m:
            _scan_each(self._over, self._over, m, self.keys, False, *small, self.counts, self._base,
                       self._cap, self.nb)
        if nbig:
            _merge_big(self.counts, big, self._big_idx, nbig, self.rank_of, self._bbase, self._bcnt,
                       bnb, half, self.start, self.nb, self._off)
        _remember(order, self.tot, self._prev)
        if half:
            _degrees(order, self.start, self.nb, self.rank_of, self.degree)
        _copy_state(x, h, self.x_build, self.h_build)
        self.n_big = int(nbig)
        self.n_rescanned = int(m)
        self.n_pairs = int(total)
        self.n_builds += 1
        self.valid = True

    def update(self, x, h, h_list=None) -> bool:
        """Rebuild if the skin criterion is violated (or never built); return True if rebuilt.

        ``h_list`` (cm, >= h; default h): the h the list is built with.  A particle built with
        h_list_i = h_i + delta_i keeps the criterion |x_i - x_i(build)| + h_i - h_list_i(build) <=
        skin h_list_i(build) with its true h: the argument of the module docstring with h_list at
        the build shows that no pair within the true support h_i + h_j is missed, and the particle
        may move skin h_i + (1 + skin) delta_i before a rebuild (the pairs it gains beyond its
        support are skipped by the pair loops)."""
        if (not self.valid) or needs_rebuild(x, h, self.x_build, self.h_build, self.skin):
            self.build(x, h if h_list is None else h_list)
            return True
        return False

    def invalidate(self) -> None:
        """Force a rebuild at the next :meth:`update`."""
        self.valid = False

    def pairs(self):
        """(i, j) arrays of all ordered neighbour pairs (particle indices), for tests and analysis
        (a half list gives each stored pair in both orders)."""
        cnt = np.diff(self.start)
        i = np.repeat(self.order, cnt)
        j = self.nb[: self.n_pairs].astype(np.int64)
        if self.half:
            return np.concatenate([i, j]), np.concatenate([j, i])
        return i, j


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
