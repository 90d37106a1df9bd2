"""Noisy outcome distributions ``P[τ, r]`` on Aer's density-matrix simulator.

Circuits are transpiled to ``cx, rz, sx, x`` so that the noise model acts on every
gate.  ``tabulate`` simulates every threshold and ``r < ⌈√N⌉`` up front;
``lazy_source`` only the ``(τ, r)`` a search visits, memoized per marked set
``{L < τ}`` (thresholds between the same two costs mark the same set), noise model
and ``r`` in a ``DistributionCache``, each set's density matrix kept so that a
larger ``r`` simulates only the new iterations.  Both apply the same gates in the
same order: the same numbers.
"""

from __future__ import annotations

import collections
import functools
import math
import threading

import numpy as np

from quantgraph._checks import check_int
from quantgraph.circuits.integer import IntegerQubo
from quantgraph.circuits.oracles import arithmetic_oracle, diffusion, lookup_oracle


def depolarizing_noise(one_qubit: float, two_qubit: float):
    """Aer noise model: depolarizing errors after every 1-qubit (``sx, x, rz``) and
    2-qubit (``cx``) gate, with the given probabilities."""
    from qiskit_aer.noise import NoiseModel, depolarizing_error

    for name, p in (("one_qubit", one_qubit), ("two_qubit", two_qubit)):
        if not (0 <= p <= 1):
            raise ValueError(f"{name} must be a probability in [0, 1], got {p}")
    model = NoiseModel(basis_gates=["cx", "rz", "sx", "x"])
    if one_qubit > 0:
        model.add_all_qubit_quantum_error(depolarizing_error(one_qubit, 1), ["sx", "x", "rz"])
    if two_qubit > 0:
        model.add_all_qubit_quantum_error(depolarizing_error(two_qubit, 2), ["cx"])
    return model


BASIS = ["cx", "rz", "sx", "x"]   # the noisy circuits' gates: the noise model acts on every one


def _noisy_iteration(window, threshold, optimization_level: int):
    """``(D·O_τ, n, total qubits)``: one Grover iteration transpiled to ``BASIS``."""
    from qiskit import QuantumCircuit, transpile

    arithmetic = isinstance(window, IntegerQubo)
    level = int(min(threshold, window.bounds()[1] + 1)) if arithmetic else threshold
    oracle = arithmetic_oracle(window, level) if arithmetic else lookup_oracle(window, threshold)
    n = window.n_bits if arithmetic else oracle.num_qubits
    total = oracle.num_qubits
    iteration = QuantumCircuit(total)
    iteration.compose(oracle, range(total), inplace=True)
    iteration.compose(diffusion(n), range(n), inplace=True)
    iteration = transpile(iteration, basis_gates=BASIS, optimization_level=optimization_level, seed_transpiler=0)
    return iteration, n, total


def _uniform_start(n: int, total: int):
    """``H^{⊗n}`` on the key register, in ``BASIS``."""
    from qiskit import QuantumCircuit, transpile

    prep = QuantumCircuit(total)
    prep.h(range(n))
    return transpile(prep, basis_gates=BASIS, optimization_level=0)


def tabulate(window, costs, start_threshold=np.inf, noise_model=None, optimization_level: int = 1):
    """Outcome distributions of ``grover_circuit(window, τ, r)`` on Aer's density-matrix
    simulator for every threshold GroverMin can reach from ``start_threshold`` and every
    ``r < ⌈√N⌉``: a ``grover.Tabulated`` for ``GasConfig(engine="tabulated")``.

    Circuits are transpiled to ``cx, rz, sx, x`` so that the noise model acts on every gate.
    Every threshold × ``r`` is simulated before the search starts; ``lazy_source`` simulates
    only the pairs a search visits (the same distributions, bit for bit).
    """
    import jax.numpy as jnp
    from qiskit_aer import AerSimulator

    from quantgraph.search.grover import Tabulated

    costs = np.asarray(costs, dtype=np.float64)
    N = costs.size
    R = int(math.ceil(math.sqrt(N)))
    values = np.unique(np.concatenate([costs[np.isfinite(costs)], [start_threshold, np.inf]]))
    sim = AerSimulator(method="density_matrix", noise_model=noise_model)
    probs = np.empty((values.size, R, N))
    for k, tau in enumerate(values):
        iteration, n, total = _noisy_iteration(window, tau, optimization_level)
        qc = _uniform_start(n, total)
        for r in range(R):
            if r:
                qc.compose(iteration, range(total), inplace=True)
            qc.save_probabilities(list(range(n)), label=f"r{r}")
        data = sim.run(qc).result().data(0)
        for r in range(R):
            probs[k, r] = np.asarray(data[f"r{r}"])
    return Tabulated(jnp.asarray(costs), jnp.asarray(values), jnp.asarray(probs))


def table_source(noise_model=None, optimization_level: int = 1):
    """A ``source`` for ``search.engines.Tabulated``: each window's costs → ``tabulate``
    on the lookup oracle of those costs under ``noise_model`` (Aer, density matrix), so
    ``solve``'s closed loop samples gate-level outcomes.  Use ``Tabulated(source=...,
    max_bits=n)`` with small windows: each table simulates every threshold and ``r``
    (``lazy_source`` with ``LazyTabulated`` simulates only the visited ones)."""
    return functools.partial(_tabulate_window, noise_model=noise_model, optimization_level=optimization_level)


def _tabulate_window(costs, noise_model=None, optimization_level: int = 1):
    return tabulate(np.asarray(costs), costs, np.inf, noise_model, optimization_level)


MAX_DENSITY_MATRIX_QUBITS = 12   # 16·4^12 bytes = 256 MiB per state


class _Entry:
    """One marked set's distributions ``probs[r]``, ``r = 0 … len − 1``, its transpiled
    iteration, and the density matrix after ``len − 1`` iterations (``None`` once dropped)."""

    __slots__ = ("probs", "iteration", "state")

    def __init__(self, iteration):
        self.probs, self.iteration, self.state = [], iteration, None


class DistributionCache:
    """Host memo of gate-level outcome distributions, shared by every ``lazy_source`` given it.

    Keyed by (noise model, optimization level, ``N``, the marked set ``{L < τ}``): each
    entry holds ``P[r]`` for ``r = 0 … r_max`` (every ``r`` up to the largest asked so far)
    and the density matrix after ``r_max`` iterations, from which a larger ``r`` goes on
    (only ``r_max < ⌈√N⌉ − 1``; kept within ``state_bytes``, the least recently used first
    dropped, after which a larger ``r`` starts again from ``|u⟩``: the same numbers).
    ``simulations`` counts Aer runs, ``iterations`` the Grover iterations they simulated.
    """

    def __init__(self, state_bytes: int = 2**28):
        self.state_bytes = check_int("state_bytes", state_bytes, 0)
        self.entries: collections.OrderedDict = collections.OrderedDict()
        self.simulations = 0
        self.iterations = 0
        self.lock = threading.RLock()

    def __len__(self) -> int:
        """Distributions held (marked sets × rotation counts)."""
        return sum(len(e.probs) for e in self.entries.values())

    @property
    def held_state_bytes(self) -> int:
        return sum(e.state.nbytes for e in self.entries.values() if e.state is not None)

    def clear(self) -> None:
        with self.lock:
            self.entries.clear()
            self.simulations = self.iterations = 0

    def _trim_states(self) -> None:
        """Drop the least recently used density matrices until they fit ``state_bytes``."""
        held = self.held_state_bytes
        for entry in self.entries.values():
            if held <= self.state_bytes:
                break
            if entry.state is not None:
                held -= entry.state.nbytes
                entry.state = None


DEFAULT_CACHE = DistributionCache()


def _noise_fingerprint(noise_model) -> str:
    """A noise model's content as text (Aer's random error ids left out): equal models, equal text."""
    import json

    def strip(node):
        if isinstance(node, dict):
            return {k: strip(v) for k, v in node.items() if k != "id"}
        if isinstance(node, list):
            return [strip(v) for v in node]
        return node

    if noise_model is None:
        return "ideal"
    return json.dumps({"basis_gates": sorted(noise_model.basis_gates),
                       "errors": strip(noise_model.to_dict(serializable=True))}, sort_keys=True)


class LazySource:
    """``source(costs, τ, r) -> P`` ``(N,)`` for ``search.engines.LazyTabulated``: the key
    register's distribution after ``r`` iterations of ``D·O_τ`` (lookup oracle marking
    ``{L < τ}``) from ``|u⟩`` on Aer's density-matrix simulator under ``noise_model``, the
    circuits of ``tabulate`` (so the same numbers).  Memoized in ``cache`` per marked set: a
    ``(τ, r)`` already asked for (at any ``τ`` marking the same set, from any window) costs a
    lookup; a larger ``r`` than held simulates only the iterations not yet simulated.
    Sources with equal noise models, level and cache are equal (one compiled search)."""

    def __init__(self, noise_model=None, optimization_level: int = 1, cache: DistributionCache | None = None):
        from qiskit_aer import AerSimulator
        from qiskit_aer.noise import NoiseModel

        if noise_model is not None and not isinstance(noise_model, NoiseModel):
            raise TypeError(f"noise_model must be a qiskit_aer NoiseModel or None, got {type(noise_model).__name__}")
        if cache is not None and not isinstance(cache, DistributionCache):
            raise TypeError(f"cache must be a DistributionCache or None, got {type(cache).__name__}")
        self.noise_model = noise_model
        self.optimization_level = check_int("optimization_level", optimization_level, 0, 3)
        self.cache = DEFAULT_CACHE if cache is None else cache
        self.setting = (_noise_fingerprint(noise_model), self.optimization_level)
        self.simulator = AerSimulator(method="density_matrix", noise_model=noise_model)

    def __eq__(self, other):
        return (isinstance(other, LazySource) and self.setting == other.setting
                and self.cache is other.cache)

    def __hash__(self):
        return hash((self.setting, id(self.cache)))

    def __reduce__(self):
        """Pickles (for worker processes) as its settings on the receiving process's ``DEFAULT_CACHE``."""
        if self.cache is not DEFAULT_CACHE:
            raise TypeError("a LazySource with its own DistributionCache does not pickle (the cache stays in "
                            "this process); use lazy_source(noise_model) on DEFAULT_CACHE")
        return LazySource, (self.noise_model, self.optimization_level)

    def __repr__(self):
        noise = "ideal" if self.noise_model is None else "noisy"
        return f"LazySource({noise}, optimization_level={self.optimization_level})"

    def __call__(self, costs, threshold, rotations) -> np.ndarray:
        costs = np.asarray(costs, dtype=np.float64)
        n = int(round(math.log2(costs.size))) if costs.size else 0
        if costs.ndim != 1 or n < 1 or 2**n != costs.size:
            raise ValueError(f"costs must be a 1-D array of 2**n entries (n >= 1), got shape {costs.shape}")
        if n > MAX_DENSITY_MATRIX_QUBITS:
            raise ValueError(f"the window has {n} bits; the density-matrix simulator here holds at most "
                             f"{MAX_DENSITY_MATRIX_QUBITS} qubits ({16 * 4**MAX_DENSITY_MATRIX_QUBITS / 2**20:.0f} "
                             "MiB per state)")
        if np.any(np.isnan(costs)) or math.isnan(threshold):
            raise ValueError("costs and threshold must not be NaN")
        if isinstance(rotations, bool) or not isinstance(rotations, (int, np.integer)) or rotations < 0:
            raise ValueError(f"rotations must be an integer >= 0, got {rotations!r}")
        rotations = int(rotations)
        marked = costs < threshold
        key = (self.setting, costs.size, np.packbits(marked).tobytes())
        cache = self.cache
        with cache.lock:
            entry = cache.entries.get(key)
            if entry is None:
                entry = cache.entries[key] = _Entry(_noisy_iteration(costs, threshold, self.optimization_level))
            cache.entries.move_to_end(key)
            if rotations >= len(entry.probs):
                self._simulate(entry, rotations, int(math.ceil(math.sqrt(costs.size))))
                cache._trim_states()
            return entry.probs[rotations].copy()

    def _simulate(self, entry: _Entry, rotations: int, r_cap: int) -> None:
        """Extend ``entry.probs`` to ``r = rotations`` in one Aer run: from the held density
        matrix if there is one, else from ``|u⟩``."""
        from qiskit import QuantumCircuit

        iteration, n, total = entry.iteration
        if entry.state is None:
            qc, first = _uniform_start(n, total), 0
        else:
            qc, first = QuantumCircuit(total), len(entry.probs)
            qc.set_density_matrix(entry.state)
        for r in range(first, rotations + 1):
            if r:
                qc.compose(iteration, range(total), inplace=True)
            qc.save_probabilities(list(range(n)), label=f"r{r}")
        keep = rotations < r_cap - 1   # a later round may ask for more iterations
        if keep:
            qc.save_density_matrix(label="state")
        data = self.simulator.run(qc).result().data(0)
        probs = [np.asarray(data[f"r{r}"], dtype=np.float64) for r in range(first, rotations + 1)]
        entry.probs[first:] = probs
        entry.state = np.asarray(data["state"]) if keep else None
        self.cache.simulations += 1
        self.cache.iterations += rotations + 1 - max(first, 1)


def lazy_source(noise_model=None, optimization_level: int = 1, cache: DistributionCache | None = None) -> LazySource:
    """A ``source`` for ``search.engines.LazyTabulated``: Aer's outcome distribution of each
    ``(τ, r)`` GroverMin visits, simulated once and memoized; ``table_source``'s numbers.

    Args:
      noise_model: a qiskit-aer ``NoiseModel`` (e.g. ``depolarizing_noise``) or ``None`` (ideal gates).
      optimization_level: the transpiler's level for the iteration ``D·O_τ`` (0 … 3).
      cache: a ``DistributionCache``; ``None``: ``DEFAULT_CACHE``, shared across runs, seeds,
        windows and sources.
    Returns:
      ``LazySource``: ``source(costs (N,), τ, r) -> (N,)`` probabilities over the strings.
    """
    return LazySource(noise_model, optimization_level, cache)
