"""Grover engines against the closed form and against each other."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.search import grover


def _thresholds(costs):
    s = np.sort(costs)
    return [s[0] - 1.0, s[0] + 1e-12, s[len(s) // 3], s[-1], s[-1] + 1.0, np.inf]


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 10])
def test_engines_agree_and_match_closed_form(rng, n):
    N = 2**n
    costs = rng.integers(0, 7, size=N).astype(float)  # ties included
    costs[rng.integers(0, N)] = np.inf                 # a never-marked string
    analytic = jax.jit(lambda c, th, r: grover.outcome_probabilities(c, th, r, "analytic"))
    state = jax.jit(lambda c, th, r: grover.outcome_probabilities(c, th, r, "statevector"))
    for th in _thresholds(costs):
        t = int(np.sum(costs < th))
        theta = math.asin(math.sqrt(t / N))
        for r in range(int(math.pi / 4 * math.sqrt(N)) + 1):
            pa, ps = np.asarray(analytic(costs, th, r)), np.asarray(state(costs, th, r))
            assert np.max(np.abs(pa - ps)) <= 1e-10
            marked = costs < th
            closed = math.sin((2 * r + 1) * theta) ** 2
            np.testing.assert_allclose(ps[marked].sum(), closed, atol=1e-10)
            assert abs(ps.sum() - 1.0) <= 1e-10
            if 0 < t < N:  # uniform within each set
                assert np.ptp(ps[marked]) <= 1e-12 and np.ptp(ps[~marked]) <= 1e-12


def _chi2_pvalue(counts, probs):
    from scipy.stats import chisquare  # scipy arrives with qiskit
    keep = probs > 0
    assert counts[~keep].sum() == 0
    expected = probs[keep] * counts.sum()
    return chisquare(counts[keep], expected).pvalue


@pytest.mark.parametrize("sorted_cap_bits", [16, 5])
def test_analytic_sampler_draws_the_exact_distribution(rng, monkeypatch, sorted_cap_bits):
    """Sampling frequencies against the closed form (chi-squared, 1 % level).

    With ``WHOLE_SORT_BITS = SORTED_CAP_BITS = 5`` a 2**10-string table sorts only the 32 or
    fewer costs below its pivot, exercising the counting pass and the
    rejection draws above the pivot.
    """
    monkeypatch.setattr(grover, "SORTED_CAP_BITS", sorted_cap_bits)
    monkeypatch.setattr(grover, "WHOLE_SORT_BITS", sorted_cap_bits)
    N = 2**10
    costs = rng.normal(size=N)
    costs[:8] = np.inf
    # compiled once per case (a fresh function: the patched sizes are read when it is traced)
    table = jax.jit(lambda c: grover.analytic_table(c))(jnp.asarray(costs))
    assert table.whole == (sorted_cap_bits == 16)
    assert int(np.sum(np.isfinite(np.asarray(table.sorted_values)))) <= 2**sorted_cap_bits
    draws = 20_000
    keys = jax.random.split(jax.random.key(7), draws)
    # one compiled sampler for every (τ, r) below: both are arguments, as in GroverMin's rounds
    sample = jax.jit(jax.vmap(lambda k, th, r: grover.analytic_sample(table, k, th, r), in_axes=(0, None, None)))
    s = np.sort(costs)
    for th, r in [(s[3], 5), (s[40], 2), (s[100], 1), (s[600], 0), (s[900], 3), (np.inf, 4)]:
        assert int(grover.count_marked(table, th)) == int(np.sum(costs < th))
        idx = np.asarray(sample(keys, jnp.float64(th), r))
        probs = np.asarray(grover.outcome_probabilities(costs, th, r))
        marked = costs < th
        # set-level frequency, then uniformity inside each set over coarse bins
        p_marked = probs[marked].sum()
        freq = marked[idx].mean()
        assert abs(freq - p_marked) <= 4 * math.sqrt(p_marked * (1 - p_marked) / draws) + 1e-9
        counts = np.bincount(idx, minlength=N)
        bins = np.arange(N) // 32
        pvalue = _chi2_pvalue(np.bincount(bins, counts), np.bincount(bins, probs))
        assert pvalue > 0.01, (th, r, pvalue)


def test_table_counts_every_threshold_above_and_below_the_pivot(rng, monkeypatch):
    monkeypatch.setattr(grover, "SORTED_CAP_BITS", 6)
    monkeypatch.setattr(grover, "WHOLE_SORT_BITS", 6)
    costs = np.round(rng.normal(size=2**12), 1)  # many ties
    table = grover.analytic_table(jnp.asarray(costs))
    assert not table.whole
    kept = np.asarray(table.sorted_values)
    assert np.all(np.sort(costs[costs < float(table.pivot)]) == kept[np.isfinite(kept)])
    np.testing.assert_array_equal(costs[np.asarray(table.sorted_index)[np.isfinite(kept)]],
                                  kept[np.isfinite(kept)])
    counter = jax.jit(lambda th: grover.count_marked(table, th))
    for th in np.concatenate([np.unique(costs), [-np.inf, np.inf]]):
        assert int(counter(th)) == int(np.sum(costs < th))


def _float_sort_order(values):
    """The order XLA's stable float sort gives (which, like every XLA:CPU comparison, reads
    subnormals as zero)."""
    return np.asarray(jax.jit(lambda v: jax.lax.sort_key_val(v, jnp.arange(v.shape[0]))[1])(values))


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("kind", ["spread", "ties", "infinities", "ulps", "zeros"])
def test_stable_argsort_equals_the_stable_float_sort(rng, dtype, kind):
    for n in (1, 2, 7, 1000, 4096, 2**16):
        x = rng.normal(size=n) * 10.0 ** rng.integers(-30, 30)
        if kind == "ties":
            x = np.round(x / np.abs(x).max() * 5)                       # many ties, -0.0 and +0.0
        elif kind == "infinities":
            x[rng.random(n) < 0.3], x[rng.random(n) < 0.1] = np.inf, -np.inf
        elif kind == "ulps":                                            # neighbours one ulp apart
            x = dtype(1e8) + rng.integers(-2, 3, n) * np.spacing(dtype(1e8))
        elif kind == "zeros":                                           # signed zeros and subnormals
            x = np.where(rng.random(n) < 0.5, -0.0, 0.0) + rng.choice([0, 1, -1], n) * np.finfo(dtype).smallest_subnormal
        values = jnp.asarray(x.astype(dtype))
        order = np.asarray(jax.jit(grover.stable_argsort)(values))
        np.testing.assert_array_equal(order, _float_sort_order(values), err_msg=f"n={n}")
        if kind != "zeros":
            np.testing.assert_array_equal(order, np.argsort(np.asarray(values), kind="stable"), err_msg=f"n={n}")


def test_stable_argsort_refuses_more_than_its_position_bits():
    with pytest.raises(ValueError, match="at most 2\\*\\*16"):
        grover.stable_argsort(jnp.zeros(2**16 + 1))


def test_gas_on_a_large_window_uses_the_pivot_table_and_finds_the_minimum(rng):
    n = 18
    Q = rng.normal(size=(n, n))
    costs = qg.all_costs(qg.make_qubo((Q + Q.T) / 2, rng.normal(size=n), 0.0))
    wins = sum(float(qg.grover_min(costs, jax.random.key(s)).cost) == float(jnp.min(costs))
               for s in range(20))
    assert wins >= 19


def test_statevector_sampler_matches_its_distribution(rng):
    N = 2**6
    costs = rng.normal(size=N)
    th, r = np.sort(costs)[5], 2
    keys = jax.random.split(jax.random.key(3), 20_000)
    idx = np.asarray(jax.vmap(lambda k: grover.statevector_sample(jnp.asarray(costs), k, th, r))(keys))
    probs = np.asarray(grover.outcome_probabilities(costs, th, r, "statevector"))
    assert _chi2_pvalue(np.bincount(idx, minlength=N), probs) > 0.01


def test_unknown_engine_is_refused():
    with pytest.raises(ValueError, match="engine must be one of"):
        grover.outcome_probabilities(jnp.zeros(4), 1.0, 1, "quantum")


@pytest.mark.parametrize("fidelity", [0.9, 0.5])
def test_depolarizing_model_mixes_towards_uniform(rng, fidelity):
    N = 2**6
    costs = rng.normal(size=N)
    th = np.sort(costs)[3]
    t = 3
    for r in range(7):
        for engine in ("analytic", "statevector"):
            p = np.asarray(grover.outcome_probabilities(costs, th, r, engine, fidelity))
            closed = fidelity**r * math.sin((2 * r + 1) * math.asin(math.sqrt(t / N))) ** 2 \
                + (1 - fidelity**r) * t / N
            assert abs(p[costs < th].sum() - closed) <= 1e-12 and abs(p.sum() - 1) <= 1e-12


def test_noisy_gas_measurements_follow_the_model(rng):
    """The depolarizing wrapper around the analytic engine samples ``f^r p_ideal + (1 − f^r)/N``."""
    from quantgraph.search.engines import Analytic, Depolarized

    N = 2**6
    costs = jnp.asarray(rng.normal(size=N))
    th, r, f = float(np.sort(np.asarray(costs))[2]), 3, 0.7
    engine = Depolarized(Analytic(), f)
    table = engine.prepare(costs)
    keys = jax.random.split(jax.random.key(1), 40_000)
    idx = np.asarray(jax.vmap(lambda k: engine.measure(table, k, th, r, None, N))(keys))
    probs = np.asarray(grover.outcome_probabilities(costs, th, r, "analytic", f))
    assert _chi2_pvalue(np.bincount(idx, minlength=N), probs) > 0.01
