"""``solve_batch`` over keys, initial states and batched problems: bit for bit a loop of ``solve``."""

import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.search.results import RESULTS, SolveError
from quantgraph.solver.batch import batch_bytes, first_element

PAPER_DI = qg.QuantGraphConfig()  # the paper's double integrator: M = 6, N_c = 2, 11 windows of 12 bits
TINY = qg.QuantGraphConfig(global_bits=3)  # for the checks, which run before any compilation


def assert_element_equals(batch: qg.Solution, i: int, single: qg.Solution) -> None:
    """Element ``i`` of ``batch`` is ``single``, field by field, bit for bit (NaN where NaN)."""
    for field in single._fields:
        want, got = getattr(single, field), getattr(batch, field)
        assert (want is None) == (got is None), field
        for w, g in zip(jax.tree.leaves(want), jax.tree.leaves(got)):
            np.testing.assert_array_equal(np.asarray(g)[i], np.asarray(w), err_msg=f"{field} of element {i}")


def initial_states(n: int, seed: int = 0) -> np.ndarray:
    """``n`` double-integrator states, position in ``[−1, 1]``, velocity in ``[−2, 2]``."""
    return np.random.default_rng(seed).uniform([-1.0, -2.0], [1.0, 2.0], (n, 2))


def test_64_initial_states_equal_a_loop_of_single_solves():
    x0 = initial_states(64)
    keys = jax.random.split(jax.random.key(1), 64)
    batch = qg.solve_batch(qg.double_integrator_problem(), keys, PAPER_DI, x0=x0)
    assert batch.xs.shape == (64, 13, 2)
    np.testing.assert_array_equal(np.asarray(batch.xs[:, 0]), x0)
    for i in range(64):
        assert_element_equals(batch, i, qg.solve(qg.double_integrator_problem(x0=x0[i]), keys[i], PAPER_DI))
    one_key = qg.solve_batch(qg.double_integrator_problem(), jax.random.key(1), PAPER_DI, x0=x0)
    for a, b in zip(jax.tree.leaves(one_key), jax.tree.leaves(batch)):  # one key stands for its split
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def _cart_pole(pole_mass, x0=(0.0, np.pi, 0.0, 0.0)):
    base = qg.cart_pole_problem(horizon=8, bits=4)
    return qg.TrajectoryProblem(qg.cart_pole(pole_mass=pole_mass), base.cost, base.grid, base.horizon,
                                jnp.asarray(x0, dtype=jnp.float64), state_bounds=base.state_bounds)


def test_8_pole_masses_and_starts_in_padded_chunks_equal_a_loop_of_single_solves(monkeypatch):
    """A batched problem (its state box batched too) and ``x0`` together, in chunks of 3, 3 and
    2 padded to 3; start 5 leaves the box whatever the force (``infeasible``, which ``throw`` names)."""
    masses = jnp.linspace(0.05, 0.4, 8)
    problems = jax.vmap(_cart_pole)(masses)  # every leaf gains the axis B = 8
    assert problems.x0.shape == (8, 4) and problems.state_bounds[0].shape == (8, 4)
    x0 = np.array([[0.1 * i - 0.4, np.pi + 0.05 * i, 0.0, 0.0] for i in range(8)])
    x0[5] = [1.99, np.pi, 9.9, 0.0]  # q + q̇·dt > 2 at the first step
    keys = jax.random.split(jax.random.key(2), 8)
    config = qg.QuantGraphConfig(global_bits=4)
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", str(batch_bytes(first_element(problems), config, 3) + 1))
    batch = qg.solve_batch(problems, keys, config, x0=x0)
    for i in range(8):
        assert_element_equals(batch, i, qg.solve(_cart_pole(float(masses[i]), x0[i]), keys[i], config))
    np.testing.assert_array_equal(np.asarray(batch.xs[:, 0]), x0)
    assert np.asarray(batch.status)[5, 0] == RESULTS.infeasible and not bool(batch.feasible[5])
    assert np.all(np.asarray(batch.status)[:5] == RESULTS.successful)
    with pytest.raises(SolveError, match=r"infeasible.*window 0 of key 5"):
        qg.solve_batch(problems, keys, config, x0=x0, throw=True)


FOUR_DEVICES = textwrap.dedent("""
    import dataclasses, sys
    import jax, numpy as np, quantgraph as qg
    from quantgraph.search.engines import Analytic

    @dataclasses.dataclass(frozen=True)
    class OneAtATime(Analytic):  # every window wider than vmap_bits: lax.map on each device
        vmap_bits = 0

    assert len(jax.devices()) == 4, jax.devices()
    x0 = np.load(sys.argv[1])
    keys = jax.random.split(jax.random.key(4), 6)
    out = {}
    for name, gas in (("vmap", qg.GasConfig()), ("lax.map", qg.GasConfig(engine=OneAtATime()))):
        sol = qg.solve_batch(qg.double_integrator_problem(), keys, qg.QuantGraphConfig(gas=gas), x0=x0)
        out.update({f"{name}.{i}": np.asarray(a) for i, a in enumerate(jax.tree.leaves(sol))})
    np.savez(sys.argv[2], **out)
""")


@pytest.fixture(scope="module", autouse=True)
def four_device_run(tmp_path_factory):
    """``solve_batch`` on 4 CPU devices in a child process, started before the first test so
    that it compiles on another core while this process compiles its own programs."""
    folder = tmp_path_factory.mktemp("four_devices")
    x0 = initial_states(6, seed=2)
    np.save(folder / "x0.npy", x0)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu")
    child = subprocess.Popen([sys.executable, "-c", FOUR_DEVICES, str(folder / "x0.npy"), str(folder / "out.npz")],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    yield child, folder / "out.npz", x0
    if child.poll() is None:
        child.kill()
        child.wait()


def test_four_devices_split_an_uneven_batch_and_wide_windows_with_the_same_results(four_device_run):
    """6 elements on 4 devices (padded to 8), windows under ``vmap`` and under ``lax.map``:
    each element is the single ``solve``."""
    child, out_file, x0 = four_device_run
    output, _ = child.communicate(timeout=600)
    assert child.returncode == 0, output
    out = np.load(out_file)
    keys = jax.random.split(jax.random.key(4), 6)
    singles = [qg.solve(qg.double_integrator_problem(x0=x0[i]), keys[i], PAPER_DI) for i in range(6)]
    structure = jax.tree.structure(singles[0])
    for name in ("vmap", "lax.map"):
        batch = jax.tree.unflatten(structure, [out[f"{name}.{j}"] for j in range(structure.num_leaves)])
        for i in range(6):
            assert_element_equals(batch, i, singles[i])


def _tiny(dt=0.1, x0=(0.0, 0.0)):
    return qg.double_integrator_problem(bits=3, horizon=5, dt=dt, x0=x0)


def _dt_batch(n=3):
    return jax.vmap(lambda dt: _tiny(dt))(jnp.linspace(0.05, 0.25, n))


def _with_leaf(problem, index, change):
    leaves, tree = jax.tree.flatten(problem)
    leaves[index] = change(leaves[index])
    return jax.tree.unflatten(tree, leaves)


KEYS3 = jax.random.split(jax.random.key(0), 3)


@pytest.mark.parametrize("call,match", [
    (lambda: qg.solve_batch(_tiny(), KEYS3, TINY, x0=np.zeros(2)), r"x0 must have 2 dimensions, got shape \(2,\)"),
    (lambda: qg.solve_batch(_tiny(), KEYS3, TINY, x0=np.zeros((3, 3))), r"x0 must have shape \(B, 2\)"),
    (lambda: qg.solve_batch(_tiny(), KEYS3, TINY, x0=np.zeros((0, 2))), r"x0 must have shape \(B, 2\) with B >= 1"),
    (lambda: qg.solve_batch(_tiny(), KEYS3, TINY, x0=[[0.0, 0.0], [np.nan, 0.0], [0.0, 0.0]]),
     "x0 must be finite"),
    (lambda: qg.solve_batch(_cart_pole(0.1), KEYS3, TINY, x0=[[0.0, np.pi, 0.0, 0.0]] * 2 + [[3.0, 0, 0, 0]]),
     r"x0: row 2 \(\[3\. 0\. 0\. 0\.\]\) lies outside state_bounds"),
    (lambda: qg.solve_batch(_tiny(), KEYS3[:2], TINY, x0=np.zeros((3, 2))),
     "keys must be one per batch element: the batch .* has B=3 elements, got 2 keys"),
    (lambda: qg.solve_batch(_dt_batch(), jax.random.split(jax.random.key(0), 4), TINY),
     "B=3 elements, got 4 keys"),
    (lambda: qg.solve_batch(_dt_batch(), KEYS3, TINY, x0=np.zeros((4, 2))),
     "x0 has 4 rows but the batched problem has B=3 elements"),
    (lambda: qg.solve_batch(_with_leaf(_dt_batch(), 1, lambda b: b[:2]), KEYS3, TINY),
     r"every array leaf to lead with the batch axis B=3 .*; problem.system.B has shape \(2, 2, 1\)"),
    (lambda: qg.solve_batch(_with_leaf(_dt_batch(), 0, lambda a: a[0]), KEYS3, TINY),
     r"problem.system.A has shape \(2, 2\)"),
    (lambda: qg.solve_batch(jax.vmap(lambda x: _tiny(x0=x))(jnp.array([[0.0, 0.0], [jnp.nan, 0.0]])),
                            KEYS3[:2], TINY), r"the batched problem's x0 must be finite .*row 1"),
    (lambda: qg.solve_batch(_tiny(), jax.random.key(0), TINY), "keys must be a batch of PRNG keys"),
])
def test_bad_batches_get_one_clear_message(call, match):
    with pytest.raises((ValueError, TypeError), match=match):
        call()
