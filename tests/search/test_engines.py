"""Extension points: an engine and a growth schedule defined here, in the test file alone, run ``solve``."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.search.engines import ENGINES, Engine
from quantgraph.search.schedules import Geometric

CALLS = {"measure": 0}


def _count(_):
    CALLS["measure"] += 1


@dataclasses.dataclass(frozen=True)
class CountingRandomEngine(Engine):
    """A classical stand-in: every measurement is a uniform string, and each one is counted on the host."""

    name = "counting-random"
    bytes_per_string = 8

    def sample(self, data, key, threshold, rotations, marked_count):
        jax.debug.callback(_count, rotations)
        return jax.random.randint(key, (), 0, data.shape[0], dtype=jnp.int64)


@dataclasses.dataclass(frozen=True)
class AddOne:
    """A toy growth schedule: ``m ← min(m + 1, cap)``."""

    def grow(self, m, cap):
        return jnp.minimum(m + 1.0, cap)

    def rounds_to_cap(self, cap):
        return cap


def test_a_toy_engine_and_schedule_run_the_solver_and_every_measurement_is_theirs():
    problem = qg.double_integrator_problem(bits=3, horizon=5)
    gas = qg.GasConfig(engine=CountingRandomEngine(), growth=AddOne(), patience=2)
    config = qg.QuantGraphConfig(global_bits=3, control_horizon=2, gas=gas)
    CALLS["measure"] = 0
    sol = jax.block_until_ready(qg.solve(problem, jax.random.key(0), config))
    jax.effects_barrier()
    assert CALLS["measure"] == int(np.sum(sol.rounds)) > 0  # the loop measured through the toy engine only
    assert np.all(np.asarray(sol.window_cost) >= np.asarray(sol.window_min))
    assert gas.round_limit(64) > 0 and gas.schedule == AddOne()


def test_the_built_in_engines_are_objects_behind_one_protocol():
    assert set(ENGINES) == {"analytic", "counting", "statevector", "streaming", "tabulated"}
    for engine in ENGINES.values():
        assert isinstance(engine, Engine) and engine.bytes_per_string > 0
    noisy = qg.GasConfig(fidelity=0.9).search_engine
    assert noisy.inner is ENGINES["analytic"] and noisy.vmap_bits == ENGINES["analytic"].vmap_bits
    assert qg.GasConfig(growth="paper").schedule == Geometric(2.0)
    costs = jnp.asarray(np.random.default_rng(0).normal(size=64))
    by_name = qg.grover_min(costs, jax.random.key(3), config=qg.GasConfig(engine="statevector"))
    by_object = qg.grover_min(costs, jax.random.key(3), config=qg.GasConfig(engine=ENGINES["statevector"]))
    assert int(by_name.index) == int(by_object.index) and int(by_name.queries) == int(by_object.queries)


@dataclasses.dataclass(frozen=True)
class MyShifted:
    """The shifted policy written again from the protocol alone."""

    keeps_incumbent = True

    def start(self, tau, incumbent_cost):
        return incumbent_cost


@dataclasses.dataclass(frozen=True)
class MyStagnation:
    """The stagnation rule written again from the protocol alone."""

    name = "my-stagnation"

    def converged(self, since, failures_at_cap, cap, patience):
        return since >= patience * cap

    def patience_rounds(self, patience):
        return 4 * patience


def test_policies_and_stopping_rules_are_objects_too():
    problem = qg.double_integrator_problem(bits=3, horizon=5)
    keys = jax.random.split(jax.random.key(5), 3)
    named = qg.solve_batch(problem, keys, qg.QuantGraphConfig(local_bits=3, global_bits=3))
    mine = qg.solve_batch(problem, keys, qg.QuantGraphConfig(local_bits=3, global_bits=3, policy=MyShifted(),
                                                             gas=qg.GasConfig(stop=MyStagnation())))
    for a, b in zip(jax.tree.leaves(named), jax.tree.leaves(mine)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def _numpy_tables(costs):
    """Every threshold's and r's outcome distribution, by a numpy statevector written here."""
    costs = np.asarray(costs)
    n_total = costs.shape[0]
    values = np.unique(np.concatenate([costs[np.isfinite(costs)], [np.inf]]))
    probs = np.empty((values.size, int(np.ceil(np.sqrt(n_total))), n_total))
    for k, tau in enumerate(values):
        sign, psi = np.where(costs < tau, -1.0, 1.0), np.full(n_total, n_total**-0.5)
        for r in range(probs.shape[1]):
            probs[k, r] = psi**2
            psi = sign * psi
            psi = 2.0 * psi.mean() - psi
    return qg.search.grover.Tabulated(costs, values, probs)


@dataclasses.dataclass(frozen=True)
class StatevectorOnItsKey(Engine):
    """The statevector draw on the measurement key itself (as the tabulated engine draws)."""

    def measure(self, data, key, threshold, rotations, marked_count, n_total):
        return qg.search.grover.statevector_sample(data, key, threshold, rotations)


def test_a_tabulated_source_drives_the_closed_loop_like_the_statevector_engine():
    """``Tabulated(source=...)`` tabulates every window on the host (a callback): with the
    exact distributions it is the statevector inverse-CDF draw, so the closed loop (plans,
    thresholds, queries, codes) matches it, for one key and for a batch."""
    from quantgraph.search.engines import Tabulated

    problem = qg.double_integrator_problem(horizon=5)
    keys = jax.random.split(jax.random.key(3), 2)
    runs = {}
    for name, engine in (("statevector", StatevectorOnItsKey()),
                         ("tabulated", Tabulated(source=_numpy_tables, max_bits=4))):
        config = qg.QuantGraphConfig(global_bits=2, control_horizon=2, gas=qg.GasConfig(engine=engine))
        runs[name] = (qg.solve(problem, keys[0], config), qg.solve_batch(problem, keys, config))
    for one, other in zip(runs["statevector"], runs["tabulated"]):
        for field in ("plans", "thresholds", "queries", "rounds", "status", "cost"):
            np.testing.assert_array_equal(getattr(one, field), getattr(other, field), err_msg=field)
    with pytest.raises(ValueError, match="every window of the closed loop has its own costs"):
        qg.solve(problem, keys[0], qg.QuantGraphConfig(global_bits=2, gas=qg.GasConfig(engine="tabulated")))
    wide = qg.QuantGraphConfig(global_bits=3, gas=qg.GasConfig(engine=Tabulated(source=_numpy_tables, max_bits=4)))
    with pytest.raises(ValueError, match="at most max_bits=4 bits, got 6"):
        qg.solve(problem, keys[0], wide)
    with pytest.raises(ValueError, match="max_bits must be >= 1 and <= 10"):
        Tabulated(source=_numpy_tables, max_bits=11)
    with pytest.raises(TypeError, match="source must be a function"):
        Tabulated(source="aer")
    with pytest.raises(ValueError, match="only with it"):
        qg.grover_min(np.zeros(4), keys[0], config=qg.GasConfig(engine=Tabulated(source=_numpy_tables)),
                      tabulated=_numpy_tables(np.zeros(4)))
    costs = np.arange(16.0)
    padded = qg.search.engines.tabulated.padded_table(_numpy_tables, costs)
    assert padded.thresholds.shape == (18,) and np.all(np.isinf(padded.thresholds[16:]))
    with pytest.raises(ValueError, match="holding every finite cost"):
        qg.search.engines.tabulated.padded_table(lambda c: _numpy_tables(c[:8].repeat(2)), costs)
    for spoil in (lambda p: -p, lambda p: p * np.nan, lambda p: 0 * p, lambda p: 5 * p):
        bad = lambda c, spoil=spoil: _numpy_tables(c)._replace(probs=spoil(_numpy_tables(c).probs))
        with pytest.raises(ValueError, match="finite, >= 0 .round-off to -1e-12. and sum to 1"):
            qg.search.engines.tabulated.padded_table(bad, costs)
    # the padded table's size per string at 2**max_bits strings: an upper bound for the memory checks
    assert Tabulated(source=_numpy_tables, max_bits=4).bytes_per_string == 16 + 8 * 18 * 4
    assert Tabulated(max_bits=np.int64(4)).max_bits == 4 and Tabulated().bytes_per_string == 16


def _numpy_distribution(costs, threshold, rotations):
    """One ``(τ, r)``'s outcome distribution by the numpy statevector of ``_numpy_tables`` (the same operations)."""
    costs = np.asarray(costs)
    n_total = costs.shape[0]
    sign, psi = np.where(costs < threshold, -1.0, 1.0), np.full(n_total, n_total**-0.5)
    for _ in range(rotations):
        psi = sign * psi
        psi = 2.0 * psi.mean() - psi
    return psi**2


def test_a_lazy_source_is_asked_per_visited_pair_and_draws_the_tabulated_engine_strings():
    """``LazyTabulated(source)`` asks the host for the distribution of each round's ``(τ, r)`` only and
    draws as the tabulated engine does: with the same distributions, the closed loop (one key and a
    batch) and a warm-started search match ``Tabulated(source=...)`` field for field, and the source
    was asked once per round with ``r < ⌈√N⌉``."""
    from quantgraph.search.engines import LazyTabulated, Tabulated

    asked = []

    def source(costs, threshold, rotations):
        asked.append((costs.shape[0], threshold, rotations))
        return _numpy_distribution(costs, threshold, rotations)

    problem = qg.double_integrator_problem(horizon=5)
    keys = jax.random.split(jax.random.key(3), 2)
    runs = {}
    for name, engine in (("eager", Tabulated(source=_numpy_tables, max_bits=4)),
                         ("lazy", LazyTabulated(source, max_bits=4))):
        config = qg.QuantGraphConfig(global_bits=2, control_horizon=2, gas=qg.GasConfig(engine=engine))
        runs[name] = (qg.solve(problem, keys[0], config), qg.solve_batch(problem, keys, config))
    for one, other in zip(runs["eager"], runs["lazy"]):
        for field in ("plans", "thresholds", "queries", "rounds", "status", "cost"):
            np.testing.assert_array_equal(getattr(one, field), getattr(other, field), err_msg=field)
    single, batch = runs["lazy"]
    assert len(asked) == int(np.sum(single.rounds)) + int(np.sum(batch.rounds))
    assert all(n == 16 and 0 <= r < 4 for n, _, r in asked)

    costs = np.random.default_rng(0).integers(0, 9, 32).astype(float)
    costs[[3, 17]] = np.inf
    start = 4.5    # between two costs: marks {L <= 4}, the tabulated row of 5
    eager = qg.search.engines.tabulated.padded_table(_numpy_tables, costs)
    for key in jax.random.split(jax.random.key(7), 4):
        a = qg.grover_min(costs, key, start, qg.GasConfig(engine="tabulated"), tabulated=eager)
        b = qg.grover_min(costs, key, start, qg.GasConfig(engine=LazyTabulated(source, max_bits=5)))
        for field in a._fields:
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_lazy_tabulated_refuses_bad_input_and_bad_distributions():
    from quantgraph.search.engines import LazyTabulated

    good = LazyTabulated(_numpy_distribution, max_bits=4)
    with pytest.raises(TypeError, match="source must be a function"):
        LazyTabulated("aer")
    with pytest.raises(ValueError, match="max_bits must be >= 1 and <= 12"):
        LazyTabulated(_numpy_distribution, max_bits=13)
    with pytest.raises(ValueError, match="at most max_bits=4 bits, got 5"):
        qg.grover_min(np.arange(32.0), jax.random.key(0), config=qg.GasConfig(engine=good))
    with pytest.raises(ValueError, match="only with it"):
        qg.grover_min(np.arange(16.0), jax.random.key(0), config=qg.GasConfig(engine=good),
                      tabulated=_numpy_tables(np.arange(16.0)))
    with pytest.raises(ValueError, match="fidelity must be 1 with engine='lazy-tabulated'"):
        qg.GasConfig(engine=good, fidelity=0.9)
    for spoil, match in ((lambda p: p[:-1], "shape \\(15,\\); a window of N=16 strings needs \\(16,\\)"),
                         (lambda p: 2 * p, "sum to 1"), (lambda p: p - 0.01, ">= 0"),
                         (lambda p: p * np.nan, "finite")):
        bad = LazyTabulated(lambda c, t, r, spoil=spoil: spoil(_numpy_distribution(c, t, r)), max_bits=4)
        with pytest.raises(jax.errors.JaxRuntimeError, match=match):
            jax.block_until_ready(qg.grover_min(np.arange(16.0), jax.random.key(0), config=qg.GasConfig(engine=bad)))


def test_configs_with_built_in_rules_and_policies_pickle():
    """Named module-level functions (no lambdas): configs travel to worker processes."""
    import pickle

    from quantgraph.search.schedules import STOP_OBJECTS
    from quantgraph.solver.policies import POLICY_OBJECTS

    for stop in STOP_OBJECTS.values():
        for policy in POLICY_OBJECTS.values():
            config = qg.QuantGraphConfig(policy=policy, gas=qg.GasConfig(stop=stop))
            assert pickle.loads(pickle.dumps(config)) == config
