"""Time budgets and sizes (issue 27): every engine's estimate and refusal, the watch that stops a
search past its budget, one kernel behind every optimality flag, and counts from the user checked
before anything is allocated.  Rates and clocks are set by hand (monkeypatch), never timed."""

import resource
import time
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from conftest import KERNEL_RATES
from quantgraph.search import budgets
from quantgraph.search.engines import (Analytic, Counting, Depolarized, LazyTabulated, Statevector, Streaming,
                                       Tabulated, counting, statevector, streaming)
from quantgraph.search.gas import GasConfig, exact_minimum
from quantgraph.search.results import TimeBudgetExceeded
from quantgraph.solver.batch import check_batch_size
from quantgraph.window import stream

KEY = jax.random.key(0)
# amplitude updates (statevector) or strings per second: about the issue's machine (20 bits: 81 s)
RATES = KERNEL_RATES


@pytest.fixture
def rates(kernel_rates):
    """Every kernel's rate as if measured at ``RATES`` (nothing is timed: conftest's, for every test)."""
    assert budgets._RATES == RATES
    return RATES


def fake_clock(monkeypatch, step: float):
    """``time.perf_counter`` inside ``budgets`` (the watch's clock): ``step`` seconds per reading."""
    readings = iter(np.arange(0.0, 1e9, step) if step else iter(lambda: 0.0, None))
    monkeypatch.setattr(budgets, "time", types.SimpleNamespace(perf_counter=lambda: float(next(readings))))


def random_qubo(seed, n):
    rng = np.random.default_rng(seed)
    Q = rng.normal(size=(n, n))
    return qg.make_qubo((Q + Q.T) / 2, rng.normal(size=n), 0.3)


def brute_force(qubo):
    """Every string's cost by explicit bits and numpy (independent of both kernels)."""
    Q, q, c = (np.asarray(p, float) for p in qubo)
    bits = ((np.arange(2 ** q.size)[:, None] >> np.arange(q.size)) & 1).astype(float)
    return np.einsum("si,ij,sj->s", bits, Q, bits) + bits @ q + float(c)


def source(costs):  # never called: the refusals come first
    raise AssertionError("the search ran")


# ------------------------------------------------------------------ 1. every engine: estimate, refusal
ENGINES = {
    "analytic": Analytic(time_budget=1e-9),
    "counting": Counting(time_budget=1e-9),
    "statevector": Statevector(time_budget=1e-9),
    "streaming": Streaming(time_budget=1e-9),
    "tabulated": Tabulated(source=source, time_budget=1e-9),
    "lazy-tabulated": LazyTabulated(source=lambda c, t, r: source(c), time_budget=1e-9),
    "statevector+depolarizing": Depolarized(Statevector(time_budget=1e-9), 0.9),
}


@pytest.mark.parametrize("name", ENGINES)
def test_every_engine_refuses_past_its_budget_before_any_work(rates, name):
    """Each engine estimates its search and the refusal names the engine, the bits, the
    estimate, the budget and the ways out; it comes before the costs are even computed."""
    engine = ENGINES[name]
    assert budgets.estimate(engine, 8, GasConfig()).seconds() > 0
    start = time.perf_counter()
    with pytest.raises(ValueError) as err:
        qg.grover_min(random_qubo(0, 8), KEY, config=GasConfig(engine=engine))
    assert time.perf_counter() - start < 1.0
    text = str(err.value)
    for part in (f"the {engine.name} engine's search of a window of 8 bits", "expected to take about",
                 "more than time_budget=1e-09 s", "time_budget=None))", "to run it anyway", "measured in this process"):
        assert part in text, (part, text)


def test_estimates_are_the_stated_work_at_the_measured_rates(rates):
    """By hand: the statevector engine ``((patience + 3)·√N + 4·(12n + 16))·N`` amplitude updates
    under the stagnation rule, the query budget plus √N and the round limit under 'budget'; the
    in-memory engines 48 passes and 4096 strings per round; the stream 6 passes and the rows' work."""
    n, N = 16, 2**16
    config = GasConfig()
    want = ((4 + 3) * 256 + 4 * (12 * 16 + 16)) * N / RATES["statevector iteration"]
    assert Statevector().estimate(n, config).seconds() == pytest.approx(want, rel=1e-12)
    budget = GasConfig(stop="budget")
    want = (22.5 * 256 + 1.4 * 16**2 + 256 + 4 * budget.round_limit(N)) * N / RATES["statevector iteration"]
    assert Statevector().estimate(n, budget).seconds() == pytest.approx(want, rel=1e-12)
    for engine in (Analytic(), Counting()):
        want = (48 * N + 4096 * (12 * 16 + 16)) / RATES["memory pass"]
        assert engine.estimate(n, config).seconds() == pytest.approx(want, rel=1e-12)
    rows = 2 ** (30 - 8)  # 30 bits: rows of 2^8 strings
    want = (6 * 2**30 + 27.5 * 2**24 * rows / 2**22) / RATES["stream pass"]
    assert Streaming().estimate(30, config).seconds() == pytest.approx(want, rel=1e-12)
    assert streaming.estimate_seconds(30) == pytest.approx(want, rel=1e-12)


def test_the_issues_22_variable_statevector_lp_is_refused_at_once(rates, tmp_path, capsys):
    """``solve-qubo --engine statevector`` on 22 variables: refused in one line, naming the
    statevector engine, 22 bits, its default budget and the analytic engine, before any work
    (on the issue's machine the search took minutes); 12 bits run as before."""
    from quantgraph.cli import main

    lp = tmp_path / "big.lp"
    lp.write_text("Minimize\n " + " + ".join(f"x{i}" for i in range(22)) + "\nBinaries\n "
                  + " ".join(f"x{i}" for i in range(22)) + "\nEnd\n")
    start = time.perf_counter()
    assert main(["solve-qubo", str(lp), "--engine", "statevector"]) == 2
    assert time.perf_counter() - start < 5.0
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    for part in ("statevector engine's search of a window of 22 bits", "time_budget=60 s", "engine='analytic'"):
        assert part in err, err
    with pytest.raises(ValueError, match="22 bits"):
        qg.grover_min(np.zeros(2**22), KEY, config=GasConfig(engine="statevector"))
    small = np.random.default_rng(1).normal(size=2**12)
    result = qg.grover_min(small, KEY, config=GasConfig(engine="statevector"))
    assert float(result.cost) == small[int(result.index)] and int(result.queries) > 0


@pytest.mark.parametrize("engine", ["analytic", "counting", "statevector", "streaming"])
def test_default_budgets_accept_the_paper_runs_without_measuring(monkeypatch, engine):
    """The paper's double integrator (12-bit windows, 10-bit local stage) and cart pole (14-bit
    windows) under every named engine: accepted at the pessimistic ``SLOW_RATE``, no rate measured."""
    monkeypatch.setattr(budgets, "_RATES", {})
    gas = GasConfig(engine=engine)
    for problem, config in ((qg.double_integrator_problem(), qg.QuantGraphConfig(local_bits=10, gas=gas)),
                            (qg.cart_pole_problem(), qg.QuantGraphConfig(global_bits=7, gas=gas))):
        if engine == "streaming" and problem.state_bounds is not None:
            continue  # rolled-out windows do not stream (refused for that reason, not for time)
        qg.solver.config.check_config(problem, config, "gas", True)
    assert budgets._RATES == {}


def test_time_budget_values_are_checked():
    for bad in (0, -1.0, float("nan"), float("inf"), True, "60"):
        for make in (Analytic, Counting, Statevector, Streaming, lambda **k: Tabulated(source=source, **k)):
            with pytest.raises(ValueError, match="time_budget must be a positive number of seconds or None"):
                make(time_budget=bad)
    assert Statevector(time_budget=np.int64(3)).time_budget == 3.0 and Analytic(time_budget=None).time_budget is None
    assert Statevector().time_budget == 60.0 and Analytic().time_budget == Streaming().time_budget == 600.0


def test_a_picked_stream_takes_the_replaced_engines_budget():
    from quantgraph.search.gas import streaming_config

    assert streaming_config(GasConfig()).base_engine == Streaming(time_budget=600.0)
    assert streaming_config(GasConfig(engine=Counting(time_budget=None))).base_engine == Streaming(time_budget=None)
    assert streaming_config(GasConfig(engine=Analytic(time_budget=5.0), fidelity=0.5)).search_engine.time_budget == 5.0


def test_the_statevector_function_refuses_absurd_rotations(rates):
    """``r·N`` amplitude updates past its budget (``10¹²`` rotations of 16 amplitudes: days)."""
    with pytest.raises(ValueError, match=r"1000000000000 Grover iterations over 16 amplitudes .* time_budget=60 s"):
        qg.statevector(np.arange(16.0), 5.0, 10**12)
    with pytest.raises(ValueError, match="time_budget=None"):
        qg.outcome_probabilities(np.arange(16.0), 5.0, 10**12, "statevector")
    # by hand: marking {0} flips 0.5 to -0.5; the diffusion 2·mean − ψ with mean 0.25 gives (1, 0, 0, 0)
    np.testing.assert_allclose(np.asarray(qg.statevector(np.arange(4.0), 0.5, 1, time_budget=None)),
                               [1.0, 0.0, 0.0, 0.0], atol=1e-15)


# ------------------------------------------------------------------ 2. measured rates and the watch
def test_a_rate_is_the_median_of_three_timed_runs_of_the_kernel(monkeypatch):
    monkeypatch.setattr(budgets, "_RATES", {})
    readings = iter([0.0, 3.0, 10.0, 11.0, 20.0, 22.0])  # three runs of 3, 1 and 2 s after the warm-up
    monkeypatch.setattr(budgets, "time", types.SimpleNamespace(perf_counter=lambda: next(readings)))
    calls = []

    def make():
        calls.append("made")
        return lambda: calls.append("run") or jnp.zeros(1)

    assert budgets.measured_rate("kernel", make, 1000) == 500.0   # the median: 2 s
    assert calls == ["made"] + ["run"] * 4
    assert budgets.measured_rate("kernel", make, 1000) == 500.0 and len(calls) == 5  # once per process


def test_each_engine_measures_its_own_kernel(monkeypatch):
    """Each engine's rate is its kernel over its strings; each kernel runs (once, untimed: the rates
    of every other test are pinned) and gives its answer on zeros: every amplitude marked, every
    cost below 0.5, no string below 0."""
    seen, ran = {}, {}

    def measure(name, make, strings):
        ran[name] = np.asarray(jax.block_until_ready(make()()))
        return seen.setdefault(name, strings)

    monkeypatch.setattr(budgets, "measured_rate", measure)
    assert statevector.iteration_rate() == 16 * 2**20
    assert counting.memory_pass_rate() == 2**22
    assert streaming.pass_rate() == 2**24
    assert set(seen) == {"statevector iteration", "memory pass", "stream pass"}
    assert ran["statevector iteration"].shape == (2**20,) and np.all(np.isfinite(ran["statevector iteration"]))
    assert int(ran["memory pass"]) == 2**22 and not ran["stream pass"].any()


WATCHED = [("statevector", lambda b: GasConfig(engine=Statevector(time_budget=b)), 8),
           ("analytic", lambda b: GasConfig(engine=Analytic(time_budget=b)), 8),
           ("counting", lambda b: GasConfig(engine=Counting(time_budget=b)), 8),
           ("streaming", lambda b: GasConfig(engine=Streaming(time_budget=b)), 10)]


@pytest.mark.parametrize("name, make, n", WATCHED, ids=[w[0] for w in WATCHED])
def test_a_search_running_past_its_budget_is_stopped(rates, monkeypatch, name, make, n):
    """The estimate passed (the rates say a millisecond) but the clock says 1000 s per step (a
    machine far slower than measured): the search stops at its first step with a clear error."""
    monkeypatch.setattr(budgets, "WATCH_SECONDS", 0.0)  # watch even this small search
    fake_clock(monkeypatch, 1000.0)
    config = make(17.25)  # a budget of its own: a fresh compiled search, with its watch
    with pytest.raises(TimeBudgetExceeded, match=rf"the {name} engine's search of a window of {n} bits ran past "
                                                 r"its time_budget=17.25 s \(1e\+03 s when checked\)"):
        qg.grover_min(random_qubo(1, n), KEY, config=config)


def test_a_watched_search_in_budget_is_the_unwatched_search(rates, monkeypatch):
    """The watch changes nothing but the time it allows: same key, same result, bit for bit."""
    qubo = random_qubo(2, 8)
    unwatched = qg.grover_min(qubo, KEY, config=GasConfig(engine=Statevector(time_budget=31.5)))
    monkeypatch.setattr(budgets, "WATCH_SECONDS", 0.0)
    fake_clock(monkeypatch, 0.0)
    watched = qg.grover_min(qubo, KEY, config=GasConfig(engine=Statevector(time_budget=32.5)))
    assert budgets.watched(Statevector(time_budget=32.5), 8, GasConfig())
    for a, b in zip(jax.tree.leaves(watched), jax.tree.leaves(unwatched)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_a_batched_closed_loop_stops_at_the_first_window_past_the_budget(rates, monkeypatch):
    monkeypatch.setattr(budgets, "WATCH_SECONDS", 0.0)
    fake_clock(monkeypatch, 1000.0)
    problem = qg.double_integrator_problem(horizon=3)
    config = qg.QuantGraphConfig(global_bits=3, gas=GasConfig(engine=Statevector(time_budget=18.5)))
    with pytest.raises(TimeBudgetExceeded, match="statevector engine's search of a window of 6 bits .*18.5 s"):
        qg.solve_batch(problem, jax.random.split(KEY, 2), config)  # under vmap: one check per batch step


def test_small_searches_compile_no_watch():
    for engine, n in ((Statevector(), 12), (Analytic(), 20), (Counting(), 20), (Streaming(), 20)):
        assert not budgets.watched(engine, n, GasConfig())
    assert budgets.watched(Streaming(), 28, GasConfig()) and not budgets.watched(Streaming(time_budget=None), 28,
                                                                                  GasConfig())
    assert budgets.watched(LazyTabulated(source=source), 4, GasConfig())  # host calls: always


# ------------------------------------------------------------------ 3. one kernel behind each flag
def test_a_streamed_result_is_checked_against_the_streams_own_minimum():
    """A QUBO whose optimum the stream and all_costs round differently (in the last digit): the
    old report compared a streamed search's cost (the stream's number) with all_costs's minimum,
    flagging it optimal while the two printed numbers differ; exact_minimum takes both from the
    stream, so optimal holds exactly when they are equal.  (A streamed search's costs are the
    stream's, bit for bit: test_streaming.)"""
    qubo = random_qubo(1, 10)
    truth = brute_force(qubo)
    best, second = (int(i) for i in np.argsort(truth)[:2])
    matrix = np.asarray(qg.all_costs(qubo))
    in_memory = qg.grover_min(qubo, KEY)
    tables = stream.stream_tables(qubo)
    found = in_memory._replace(index=jnp.int64(best), cost=stream.costs_at(tables, best), streamed=jnp.bool_(True))
    # the old report: optimal by all_costs on both sides, the objective printed from the stream
    assert matrix[best] == matrix.min() and float(found.cost) != matrix.min()
    exact = exact_minimum(qubo, found)
    assert exact.optimal and exact.cost == float(found.cost) and exact.index == best
    assert exact.cost == pytest.approx(truth.min(), rel=1e-13)
    missed = found._replace(index=jnp.int64(second), cost=stream.costs_at(tables, second))
    check = exact_minimum(qubo, missed)
    assert not check.optimal and check.cost == exact.cost and check.index == best
    check = exact_minimum(qubo, in_memory)  # in memory: all_costs on both sides
    assert check.cost == matrix.min() and check.optimal == (float(in_memory.cost) == matrix.min())
    with pytest.raises(ValueError, match="one search of this QUBO's 8 bits, got bits of shape \\(10,\\)"):
        exact_minimum(random_qubo(1, 8), in_memory)


def test_enumerating_a_huge_streamed_window_is_refused(rates):
    """exact_minimum's streamed pass (2^40 strings: an hour at the stream's rate) is timed too."""
    fake = qg.GasResult(*(jnp.int64(0),) * 11)._replace(bits=jnp.zeros(40, jnp.int64), cost=jnp.float64(0.0),
                                                         streamed=jnp.bool_(True))
    qubo = qg.make_qubo(np.zeros((40, 40)), np.zeros(40))
    with pytest.raises(ValueError, match=r"enumerating a streamed window of 40 bits is expected to take about 3\.67e\+03 s"):
        exact_minimum(qubo, fake)


# ------------------------------------------------------------------ 4. sizes from the user
TWO_BILLION = 2_000_000_000
DI = qg.double_integrator_problem()


def huge_horizon():
    return qg.solve(qg.double_integrator_problem(horizon=TWO_BILLION), KEY)


SIZES = {
    "x0 rows": (lambda: qg.solve_batch(DI, KEY, x0=np.broadcast_to(np.zeros(2), (TWO_BILLION, 2))),
                "a batch of 2000000000 elements .* at most \\d+ elements fit"),
    "keys": (lambda: qg.solve_batch(DI, np.broadcast_to(np.array([0, 1], np.uint32), (TWO_BILLION, 2))),
             "a batch of 2000000000 elements"),
    "a count of seeds": (lambda: check_batch_size(DI, qg.QuantGraphConfig(), TWO_BILLION, "--seeds"),
                         "--seeds: a batch of 2000000000 elements"),
    "a cost table": (lambda: qg.grover_min(np.broadcast_to(0.0, (2**40,)), KEY),
                     "2\\*\\*40 strings and needs .* GiB"),
    "a table to simulate": (lambda: qg.statevector(np.broadcast_to(0.0, (2**40,)), 0.0, 1),
                            "costs has 1099511627776 entries"),
    "max_rounds": (lambda: GasConfig(max_rounds=TWO_BILLION), "max_rounds must be >= 1 and <= 1048576"),
    "bits": (lambda: qg.solve(DI, KEY, qg.QuantGraphConfig(global_bits=31)), "62 bits|more than the streaming"),
}


@pytest.mark.parametrize("name", SIZES)
def test_absurd_sizes_are_refused_at_once(name):
    call, match = SIZES[name]
    before, start = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, time.perf_counter()
    with pytest.raises(ValueError, match=match):
        call()
    assert time.perf_counter() - start < 1.0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200_000  # KiB: nothing was allocated


def test_a_huge_horizon_is_refused_before_its_windows_are_listed():
    problem = qg.double_integrator_problem(horizon=TWO_BILLION)
    start = time.perf_counter()
    with pytest.raises(ValueError, match="horizon T=2000000000 holds .* GiB .* use a shorter horizon"):
        qg.solve(problem, KEY)
    assert time.perf_counter() - start < 1.0


def test_a_rollout_batch_and_a_stream_enumeration_are_sized_first(monkeypatch):
    problem = qg.double_integrator_problem()  # 12-bit windows: 32 KiB of costs, 80 bytes per string rolled out
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "200000")
    with pytest.raises(ValueError, match=r"batch_size=4096 rolls out 4096 strings .* use batch_size <= 2090"):
        qg.window_costs(problem, problem.x0, 0, 2, batch_size=4096)
    costs = qg.window_costs(problem, problem.x0, 0, 2, batch_size=2048)
    assert costs.shape == (4096,)
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "20000")
    with pytest.raises(ValueError, match="stream_costs: a window of 12 bits"):
        stream.stream_costs(stream.stream_tables(random_qubo(3, 12)))
    with pytest.raises(TypeError, match="must be an integer"):
        check_batch_size(problem, qg.QuantGraphConfig(), 2e9)
