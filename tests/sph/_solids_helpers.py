"""Shared helpers of the solids SPH tests (not a test module)."""
import contextlib

import numba


@contextlib.contextmanager
def single_thread():
    """Run numba kernels on one thread: the CI problems are small (<= ~1000 particles) and
    launch/barrier-bound, and on a loaded 2-core machine the parallel barriers cost more than they
    save (measured: a 400-particle 1-D run took 0.45 s on 1 thread vs 9 s on 2 under load)."""
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(old)


def run(integ, t_end, every=None, callback=None):
    """Step ``integ`` from 0 to t_end (s); call callback(t) every ``every`` steps."""
    t, n = 0.0, 0
    while t < t_end:
        t += integ.step(t, t_end)
        n += 1
        if callback is not None and every and n % every == 0:
            callback(t)
    return t, n
