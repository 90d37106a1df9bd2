"""Extension points: an engine and a growth schedule defined here, in the test file alone, run ``solve``."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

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
    assert set(ENGINES) == {"analytic", "statevector", "tabulated"}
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
