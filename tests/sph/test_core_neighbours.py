"""Cell-list neighbour search against scipy's cKDTree; cubic-spline kernel normalisation."""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial import cKDTree

from sph.kernel import kernel_dwdr_array, kernel_w_array
from sph.neighbours import NeighbourList


def _kdtree_pairs(x, h, factor=1.0):
    """Reference: cKDTree ball query of radius factor (h_i + h_max), filtered to r < factor (h_i + h_j)."""
    tree = cKDTree(x)
    out = set()
    cand = tree.query_ball_point(x, factor * (h + h.max()), return_sorted=False)
    for i, js in enumerate(cand):
        js = np.asarray(js, dtype=np.int64)
        r = np.linalg.norm(x[js] - x[i], axis=1)
        keep = js[(r < factor * (h[i] + h[js])) & (js != i)]
        out.update((i, int(j)) for j in keep)
    return out


def _cloud(kind, dim, n, rng):
    if kind == "random":
        x = np.zeros((n, 3))
        ext = np.array([1.0, 0.7, 0.4][:dim])
        x[:, :dim] = rng.random((n, dim)) * ext
        dx = (ext.prod() / n) ** (1 / dim)
    else:
        k = int(round(n ** (1 / dim)))
        g = np.arange(k) * (1.0 / k)
        grids = np.meshgrid(*([g] * dim), indexing="ij")
        x = np.zeros((k ** dim, 3))
        for d in range(dim):
            x[:, d] = grids[d].ravel()
        dx = 1.0 / k
    h = 1.2 * dx * (0.5 + rng.random(x.shape[0]))       # varying h, factor 3 range
    return x, h


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("kind", ["random", "lattice"])
@pytest.mark.parametrize("skin", [0.0, 0.2])
def test_neighbours_equal_kdtree(dim, kind, skin):
    rng = np.random.default_rng(10 * dim + len(kind))
    x, h = _cloud(kind, dim, {1: 300, 2: 900, 3: 1728}[dim], rng)
    nl = NeighbourList(len(x), dim, skin=skin, capacity_per_particle=4)   # forces a buffer grow
    nl.build(x, h)
    i, j = nl.pairs()
    got = set(zip(i.tolist(), j.tolist()))
    assert len(got) == nl.n_pairs                    # no duplicates
    ref = _kdtree_pairs(x, h, 1.0 + skin)
    assert got == ref
    assert nl.n_pairs > {1: 3, 2: 10, 3: 30}[dim] * len(x)   # a realistic neighbour count
    # second build: the single-pass path (scratch table), also after the particles moved
    x2 = x.copy()
    x2[:, :dim] += 0.3 * h.mean() * rng.normal(size=(len(x), dim))
    for xx, want in ((x, ref), (x2, _kdtree_pairs(x2, h, 1.0 + skin))):
        nl.build(xx, h)
        assert nl.tmp is not None
        i, j = nl.pairs()
        assert set(zip(i.tolist(), j.tolist())) == want and nl.n_pairs == len(want)


def test_skin_keeps_list_valid_until_rebuild():
    rng = np.random.default_rng(3)
    x, h = _cloud("random", 3, 1500, rng)
    nl = NeighbourList(len(x), 3, skin=0.2)
    nl.build(x, h)
    # move every particle by less than skin/2 h and grow h by less than skin/2: no rebuild needed
    step = rng.normal(size=x.shape)
    step *= (0.099 * h / np.linalg.norm(step, axis=1))[:, None]
    x2, h2 = x + step, h * 1.099
    assert nl.update(x2, h2) is False
    i, j = nl.pairs()
    r = np.linalg.norm(x2[i] - x2[j], axis=1)
    stored = set(zip(i[r < h2[i] + h2[j]].tolist(), j[r < h2[i] + h2[j]].tolist()))
    assert stored == _kdtree_pairs(x2, h2)          # every true pair is still in the list
    x3 = x2.copy()
    x3[7] += 0.2 * h[7]                             # beyond skin/2 h: must rebuild
    assert nl.update(x3, h2) is True


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("skin", [0.0, 0.1])
def test_few_expanded_particles_big_path(dim, skin):
    """A few particles with h 5-40x the others (expanded ejecta): the "big" path (own wide
    search + reverse entries) must give exactly the cKDTree pairs, and smaller cells."""
    rng = np.random.default_rng(7 * dim)
    x, h = _cloud("random", dim, {1: 400, 2: 900, 3: 2000}[dim], rng)
    nb = max(2, len(x) // 300)
    h[:nb] *= rng.uniform(5, 40, nb)
    x[:nb, :dim] += rng.normal(size=(nb, dim)) * 0.5          # some inside, some outside the cloud
    nl = NeighbourList(len(x), dim, skin=skin)
    for rep in range(2):                                      # two-pass, then single-pass build
        nl.build(x, h)
        assert nl.n_big >= nb
        i, j = nl.pairs()
        got = set(zip(i.tolist(), j.tolist()))
        assert len(got) == nl.n_pairs
        assert got == _kdtree_pairs(x, h, 1.0 + skin)
    assert nl.geom[0] < 2 * h.max()                           # cells sized for the small particles


def test_far_flung_particles_do_not_blow_up_memory():
    """Ejecta 1e6 smoothing lengths away: cells are hashed, not a dense grid."""
    rng = np.random.default_rng(4)
    x, h = _cloud("random", 3, 500, rng)
    x[:5] += 1e5
    nl = NeighbourList(len(x), 3, skin=0.0)
    nl.build(x, h)
    i, j = nl.pairs()
    assert set(zip(i.tolist(), j.tolist())) == _kdtree_pairs(x, h)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_kernel_normalisation_and_derivative(dim):
    h = 0.37
    shell = {1: lambda r: 2.0, 2: lambda r: 2 * np.pi * r, 3: lambda r: 4 * np.pi * r * r}[dim]
    norm, _ = quad(lambda r: kernel_w_array(r, h, dim) * shell(r), 0, 2 * h, points=[h], epsabs=1e-13)
    assert norm == pytest.approx(1.0, abs=1e-10)
    r = np.linspace(0.01, 1.99, 50) * h
    fd = (kernel_w_array(r + 1e-7, h, dim) - kernel_w_array(r - 1e-7, h, dim)) / 2e-7
    assert np.allclose(kernel_dwdr_array(r, h, dim), fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    assert kernel_w_array(2 * h, h, dim) == 0.0 and np.all(kernel_dwdr_array(r, h, dim) <= 0)
