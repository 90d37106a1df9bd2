"""Shared helpers: independent numpy references (never the library's own code)."""

import math
import os

import numpy as np
import pytest

# qdk (the [hardware] extra's resource estimator) starts a telemetry thread that posts usage over the
# network; the tests make no network calls, so it is off here (a user's own setting is kept)
os.environ.setdefault("QDK_PYTHON_TELEMETRY", "none")
# no persistent compilation cache in the suite (the CLI and notebooks turn one on by default): the tests
# would fill the user's cache folder, and tests/test_cache.py checks the cache in processes of its own
os.environ["QUANTGRAPH_CACHE_DIR"] = "off"

import quantgraph  # noqa: F401  (enables float64)


def numpy_controls(index, bits, n_u, steps, u_min, u_max):
    """Decode string indices into controls ``(len(index), steps, n_u)`` bit by bit."""
    index = np.asarray(index, dtype=np.int64)
    out = np.zeros((index.size, steps, n_u))
    delta = (np.asarray(u_max, float) - np.asarray(u_min, float)) / (2**bits - 1)
    for k in range(steps):
        for i in range(n_u):
            level = np.zeros(index.size)
            for m in range(bits):
                j = (k * n_u + i) * bits + m
                level += ((index >> j) & 1) * 2.0**m
            out[:, k, i] = np.broadcast_to(u_min, (n_u,))[i] + delta[i] * level
    return out


def numpy_window_costs(A, B, Qs, Rs, P, xrefs, urefs, x, t, T, n_c, bits, u_min, u_max,
                       bounds=None):
    """Brute-force receding-horizon window costs by explicit numpy rollouts.

    ``Qs``/``Rs``/``urefs`` are per stage (T rows), ``xrefs`` has T + 1 rows.
    """
    n_u = B.shape[1]
    n = bits * n_u * n_c
    U = numpy_controls(np.arange(2**n), bits, n_u, n_c, u_min, u_max)
    X = np.tile(np.asarray(x, float), (2**n, 1))
    J = np.zeros(2**n)
    ok = np.ones(2**n, bool)
    for k in range(t, T):
        u = U[:, min(k - t, n_c - 1), :]
        dx = X - xrefs[k]
        du = u - urefs[k]
        J += np.einsum("si,ij,sj->s", dx, Qs[k], dx) + np.einsum("si,ij,sj->s", du, Rs[k], du)
        X = X @ A.T + u @ B.T
        if bounds is not None:
            ok &= np.all((X >= bounds[0]) & (X <= bounds[1]), axis=1)
    dx = X - xrefs[T]
    J += np.einsum("si,ij,sj->s", dx, P, dx)
    return np.where(ok, J, np.inf)


def random_spd(rng, n, scale=1.0):
    M = rng.normal(size=(n, n))
    return scale * (M @ M.T / n + 0.1 * np.eye(n))


# ------------------------------------------------------------------ cart poles by hand
def numpy_rod_step(x, f, dt=0.05, m=0.1, M=1.0, l=0.5, g=9.81):
    """The Barto–Sutton–Anderson rod, transcribed by hand (l the half length)."""
    q, th, qd, thd = x
    total = m + M
    temp = (f + m * l * thd**2 * np.sin(th)) / total
    thacc = (g * np.sin(th) - np.cos(th) * temp) / (l * (4 / 3 - m * np.cos(th) ** 2 / total))
    qacc = temp - m * l * thacc * np.cos(th) / total
    return np.array([q + qd * dt + qacc * dt**2, th + thd * dt + thacc * dt**2,
                     qd + qacc * dt, thd + thacc * dt])


def numpy_paper_step(x, F, dt=0.05, m=0.1, M=1.0, l=0.5, g=9.81):
    """The paper's eq. cart_pole as printed (θ̇, not θ̇², in q̈), and the script's integrator."""
    q, th, qd, thd = x
    mu = M + m * np.sin(th) ** 2
    thacc = ((np.cos(th) / l) * F + ((m + M) * g / l) * np.sin(th) - m * np.cos(th) * np.sin(th) * thd**2) / mu
    qacc = (F + m * np.cos(th) * np.sin(th) * g - m * l * np.sin(th) * thd) / mu
    return np.array([q + qd * dt + qacc * dt**2, th + thd * dt + thacc * dt**2, qd + qacc * dt, thd + thacc * dt])


def numpy_point_mass_step(x, F, dt=0.05, m=0.1, M=1.0, l=0.5, g=9.81):
    """The point mass at ``(q − l sin θ, l cos θ)``, its Lagrangian equations solved by hand."""
    q, th, qd, thd = x
    mu = M + m * np.sin(th) ** 2
    qacc = (F + m * g * np.sin(th) * np.cos(th) - m * l * np.sin(th) * thd**2) / mu
    thacc = (g * np.sin(th) + np.cos(th) * qacc) / l
    return np.array([q + qd * dt + qacc * dt**2, th + thd * dt + thacc * dt**2, qd + qacc * dt, thd + thacc * dt])


NUMPY_STEPS = {"paper": numpy_paper_step, "point-mass": numpy_point_mass_step, "rod": numpy_rod_step}


# Strings per second of the kernels the time budgets (quantgraph.search.budgets) read, pinned for every
# test: no test times a kernel (2–7 s a process on a loaded machine), and whether a search is refused
# never depends on the load.  About the machine (20 statevector bits: 81 s).  test_budgets
# checks the measurement itself and runs each kernel once.
KERNEL_RATES = {"statevector iteration": 1e8, "memory pass": 5e8, "stream pass": 3e8}


@pytest.fixture(autouse=True)
def kernel_rates(monkeypatch):
    from quantgraph.search import budgets

    monkeypatch.setattr(budgets, "_RATES", dict(KERNEL_RATES))
    return KERNEL_RATES


@pytest.fixture
def rng():
    return np.random.default_rng(20251215)


def assert_same_search_distribution(want, got, lowest, fields=("queries", "rounds"), level=0.01):
    """Two-sample tests at ``level`` between two batches of GroverMin results: success (``cost ==
    lowest``, a two-proportion z test) and each of ``fields`` (Kolmogorov–Smirnov)."""
    from scipy import stats

    hits = [float(np.mean(np.asarray(r.cost) == lowest)) for r in (want, got)]
    pooled = np.mean(hits)
    if 0 < pooled < 1:
        z = (hits[0] - hits[1]) / math.sqrt(2 * pooled * (1 - pooled) / np.asarray(want.cost).size)
        assert 2 * stats.norm.sf(abs(z)) > level, (hits, z)
    else:
        assert hits[0] == hits[1]
    for field in fields:
        assert stats.ks_2samp(np.asarray(getattr(want, field)), np.asarray(getattr(got, field))).pvalue > level, field
