"""Classical window searches (issue 29): simulated annealing and SCIP's MIQP against brute force."""

import math
import statistics
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quantgraph._extras import MissingExtra
from quantgraph.model.examples import double_integrator_problem
from quantgraph.search import classical
from quantgraph.window.qubo import all_costs, make_qubo, window_qubo



def _have(module):
    try:
        __import__(module)
        return True
    except ImportError:
        return False


anneal_extra = pytest.mark.skipif(not _have("dwave.samplers"), reason="needs quantgraph[classical]")
scip_extra = pytest.mark.skipif(not _have("pyscipopt"), reason="needs quantgraph[classical]")


def brute_costs(Q, q, c):
    """Every string's cost by numpy brute force, row ``s`` the bits ``(s >> j) & 1``."""
    n = q.shape[0]
    B = ((np.arange(2**n)[:, None] >> np.arange(n)) & 1).astype(float)
    return np.einsum("si,ij,sj->s", B, Q, B) + B @ q + c


def integer_qubo(n, seed):
    rng = np.random.default_rng(seed)
    return rng.integers(-9, 10, (n, n)).astype(float), rng.integers(-9, 10, n).astype(float), float(rng.integers(-5, 6))


@pytest.fixture(scope="module")
def paper_window():
    """The paper's double integrator (M = 6, N_c = 2: 12 bits), x shifted, at t = 3."""
    problem = double_integrator_problem(bits=6)
    qubo = window_qubo(problem, jnp.array([0.3, 1.0]), 3, 2)
    return qubo, np.asarray(all_costs(qubo))


def check_record(qubo, result):
    Q, q, c = (np.asarray(a, float) for a in qubo)
    assert result.index == sum(int(b) << j for j, b in enumerate(result.bits))
    assert result.cost == pytest.approx(float(brute_costs(Q, q, c)[result.index]), abs=classical.rounding_bound(qubo))
    assert result.seconds >= 0


@scip_extra
@pytest.mark.parametrize("n", range(4, 11))
def test_miqp_finds_the_brute_force_minimum(n):
    Q, q, c = integer_qubo(n, n)
    qubo = make_qubo(Q, q, c)
    result = classical.miqp(qubo)
    assert result.status == "optimal" and result.gap == 0.0
    assert result.cost == brute_costs(Q, q, c).min()     # integers: exact
    assert result.dual_bound == result.cost
    assert result.work == result.nodes >= 0 and result.work_unit == "nodes"   # 0: solved in presolve
    check_record(qubo, result)


@anneal_extra
@pytest.mark.parametrize("n", range(4, 11))
def test_anneal_finds_the_brute_force_minimum(n):
    Q, q, c = integer_qubo(n, 100 + n)
    qubo = make_qubo(Q, q, c)
    result = classical.anneal(qubo, jax.random.key(n), reads=20, sweeps=100)
    assert result.cost == brute_costs(Q, q, c).min()
    assert result.status == "best-of-reads" and result.read_costs.shape == (20,)
    assert result.cost == result.read_costs.min()
    check_record(qubo, result)


@scip_extra
def test_miqp_on_a_paper_window_is_the_exhaustive_minimum(paper_window):
    qubo, costs = paper_window
    result = classical.miqp(qubo)
    assert result.status == "optimal"
    assert result.index == int(np.argmin(costs))          # the runner-up is 123 above: a unique optimum
    # numpy and the blocked kernel round differently (terms ~1e9 cancel to ~1e4): equal to rounding
    assert abs(result.cost - float(costs.min())) <= classical.rounding_bound(qubo)
    assert result.dual_bound <= result.cost


@anneal_extra
def test_anneal_on_a_paper_window(paper_window):
    qubo, costs = paper_window
    result = classical.anneal(qubo, jax.random.key(0), reads=100, sweeps=200)
    assert result.index == int(np.argmin(costs))
    work = classical.anneal_work_to_target(qubo, result, float(costs.min()), p=0.99)
    assert 0 < work.success_lower < work.success_rate <= 1 and math.isfinite(work.work)


@anneal_extra
def test_anneal_is_reproducible_with_a_key():
    qubo = make_qubo(*integer_qubo(8, 3))
    hot = {"reads": 30, "sweeps": 1, "beta_range": (0.01, 0.02)}     # hot: reads differ from key to key
    one, two = (classical.anneal(qubo, jax.random.key(7), **hot) for _ in range(2))
    assert one.index == two.index and np.array_equal(one.read_costs, two.read_costs)
    other = classical.anneal(qubo, jax.random.key(8), **hot)
    assert not np.array_equal(one.read_costs, other.read_costs)


@anneal_extra
def test_anneal_work_counts_and_work_to_target_by_hand():
    Q, q, c = integer_qubo(3, 5)
    qubo = make_qubo(Q, q, c)
    result = classical.anneal(qubo, jax.random.key(1), reads=5, sweeps=7, beta_range=(0.1, 3.0),
                              beta_schedule_type="linear")
    assert result.work == 7 * 3 * 5 and result.work_unit == "spin updates"
    assert (result.reads, result.sweeps, result.beta_range) == (5, 7, (0.1, 3.0))
    best = brute_costs(Q, q, c).min()
    # 1 read of 4 hits: Wilson lower bound at one-sided 95 %, by hand
    hand = result._replace(read_costs=np.array([best, best + 1, best + 2, best + 1]))
    z, k, R = statistics.NormalDist().inv_cdf(0.95), 1, 4
    s = (k / R + z * z / (2 * R) - z * math.sqrt(k / R * (1 - k / R) / R + z * z / (4 * R * R))) / (1 + z * z / R)
    work = classical.anneal_work_to_target(qubo, hand, p=0.9)
    assert work.success_rate == 0.25 and work.success_lower == pytest.approx(s, rel=1e-12)
    assert work.work == math.ceil(math.log(0.1) / math.log(1 - s)) * 7 * 3 and work.runs == 4
    missed = classical.anneal_work_to_target(qubo, hand._replace(read_costs=np.full(4, best + 1)), best)
    assert missed.work == math.inf and missed.success_rate == 0


@scip_extra
def test_miqp_work_to_target_is_its_nodes():
    result = classical.miqp(make_qubo(*integer_qubo(5, 2)))
    work = classical.miqp_work_to_target(result)
    assert work.work == result.nodes and work.work_unit == "nodes" and work.success_rate == 1
    assert classical.miqp_work_to_target(result._replace(status="time-limit")).work == math.inf


def test_grover_work_to_target_is_the_p_quantile_of_successful_queries():
    from quantgraph.search.gas import grover_min

    costs = jnp.asarray(np.random.default_rng(0).permutation(512).astype(float))   # 9 bits: a shape test_gas compiles
    key = jax.random.key(0)
    work = classical.grover_work_to_target(costs, key, p=0.7, seeds=10)
    runs = [grover_min(costs, k) for k in jax.random.split(key, 10)]
    queries = sorted(float(r.queries) if float(r.cost) == 0.0 else math.inf for r in runs)
    assert work.work == queries[6]          # 7th smallest: 0.7·10 is 7.000…1 in floats, yet 7/10 ≥ 0.7
    assert work.work_unit == "oracle queries" and work.runs == 10
    assert work.success_rate == np.mean([float(r.cost) == 0.0 for r in runs])


def test_the_flip_about_an_incumbent_is_exact():
    Q, q, c = integer_qubo(7, 11)
    qubo = make_qubo(Q, q, c)
    costs = brute_costs(Q, q, c)
    rng = np.random.default_rng(0)
    for _ in range(5):
        b0, z = rng.integers(0, 2, 7), rng.integers(0, 2, 7)
        W, w = classical._flipped(qubo, b0)
        index = lambda b: int(sum(int(v) << j for j, v in enumerate(b)))  # noqa: E731
        assert costs[index(b0 ^ z)] - costs[index(b0)] == z @ W @ z + w @ z


def test_a_cost_table_is_refused():
    costs = jnp.arange(16.0)
    with pytest.raises(ValueError, match="no QUBO .*MIQP needs one"):
        classical.miqp(costs)
    with pytest.raises(ValueError, match="annealing needs its couplings"):
        classical.anneal(costs, jax.random.key(0))


@pytest.mark.parametrize("kwargs, error", [
    ({"reads": 0}, ValueError), ({"reads": -3}, ValueError), ({"reads": 2.5}, TypeError),
    ({"reads": True}, TypeError), ({"sweeps": 0}, ValueError), ({"sweeps": 10.0}, TypeError),
    ({"beta_range": (2.0, 1.0)}, ValueError), ({"beta_range": (0.0, 1.0)}, ValueError),
    ({"beta_schedule_type": "custom"}, ValueError)])
def test_anneal_bad_input(kwargs, error):
    with pytest.raises(error):
        classical.anneal(make_qubo(*integer_qubo(3, 0)), jax.random.key(0), **kwargs)


@pytest.mark.parametrize("kwargs", [{"time_limit": 0}, {"time_limit": -1.0}, {"time_limit": math.inf},
                                    {"gap": -0.1}])
def test_miqp_bad_input(kwargs):
    with pytest.raises(ValueError):
        classical.miqp(make_qubo(*integer_qubo(3, 0)), **kwargs)


@pytest.mark.parametrize("p", [0.0, 1.0, 1.5, -0.2, math.nan])
def test_work_to_target_probability_must_lie_in_the_open_unit_interval(p):
    qubo = make_qubo(*integer_qubo(3, 0))
    fake = classical.ClassicalResult(0, np.zeros(3, np.int8), 0.0, 1.0, "spin updates", 0.0, "best-of-reads",
                                     reads=1, sweeps=1, read_costs=np.zeros(1))
    with pytest.raises(ValueError, match="p must"):
        classical.anneal_work_to_target(qubo, fake, 0.0, p=p)
    with pytest.raises(ValueError, match="p must"):
        classical.grover_work_to_target(jnp.arange(4.0), jax.random.key(0), p=p)


@pytest.mark.parametrize("module, call", [
    ("dwave.samplers", lambda qubo: classical.anneal(qubo, jax.random.key(0))),
    ("pyscipopt", lambda qubo: classical.miqp(qubo))])
def test_a_missing_extra_names_the_pip_install(monkeypatch, module, call):
    monkeypatch.setitem(sys.modules, module, None)     # import now raises ImportError
    with pytest.raises(MissingExtra, match=r"pip install 'quantgraph\[classical\]'"):
        call(make_qubo(*integer_qubo(3, 0)))


@anneal_extra
@pytest.mark.parametrize("call", [classical.anneal, lambda q, k, **kw: classical.anneal_table(all_costs(q), k, **kw)])
def test_annealing_too_large_for_memory_or_time_is_refused_before_any_work(call):
    """Hostile review round 5: reads=10**12 was a raw MemoryError, and 10**5 × 10**5 ran past a minute in C."""
    qubo = make_qubo(*integer_qubo(6, 0))
    with pytest.raises(ValueError, match=r"reads of 6 bits .* more than the memory limit"):
        call(qubo, jax.random.key(0), reads=10**12)
    with pytest.raises(ValueError, match=r"expected to take about .* time_budget=1 s"):
        call(qubo, jax.random.key(0), reads=10**5, sweeps=10**5, time_budget=1.0)


@anneal_extra
def test_anneal_stops_between_reads_past_its_time_budget(monkeypatch):
    """The estimate can be low (a loaded machine): the sampler's interrupt hook stops it after a read."""
    monkeypatch.setattr(classical.budgets, "check_estimate", lambda *a, **k: None)   # a wrong estimate
    with pytest.raises(classical.TimeBudgetExceeded, match=r"of 2000 reads .* past time_budget=0.05 s"):
        classical.anneal(make_qubo(*integer_qubo(12, 0)), jax.random.key(0), reads=2000, sweeps=2000,
                         time_budget=0.05)


def test_wilson_bound_is_zero_without_a_hit_so_the_work_is_infinite():
    """The formula gives 8.5e-22 at 0 of 300 000 (rounding), which made the work a finite 3.4e23."""
    assert classical.wilson_lower(0, 300_000, 0.95) == 0.0 and classical.wilson_lower(1, 10, 0.95) > 0
    fake = classical.ClassicalResult(0, np.zeros(3, np.int8), 1.0, 1.0, "cost lookups", 0.0, "best-of-reads",
                                     reads=300_000, sweeps=10, read_costs=np.ones(300_000))
    assert classical.anneal_work_to_target(np.arange(8.0), fake).work == math.inf


def test_work_to_target_on_a_table_counts_exact_hits():
    costs = np.array([3.0, 1.0, 2.0, np.inf])
    reads = np.array([1.0, 2.0, 1.0, 1.0])                  # 3 of 4 reads at the minimum
    fake = classical.ClassicalResult(1, np.array([1, 0], np.int8), 1.0, 80.0, "cost lookups", 0.0, "best-of-reads",
                                     reads=4, sweeps=10, read_costs=reads)
    found = classical.anneal_work_to_target(costs, fake, p=0.9)
    lower = classical.wilson_lower(3, 4, 0.95)
    assert found.success_rate == 0.75 and found.success_lower == lower
    assert found.work == math.ceil(math.log(0.1) / math.log1p(-lower)) * 10 * 2
