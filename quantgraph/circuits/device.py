"""Grover outcome distributions from a device, or from a simulation of its noise, through a SamplerV2.

``device_source(backend, shots)`` is a ``source(costs, τ, r) -> p`` ``(N,)`` for
``search.engines.LazyTabulated``: each ``(τ, r)`` a search visits builds
``grover_circuit(costs, τ, r)`` (the lookup oracle marking ``{costs < τ}``), measures the key
register into a classical register ``key``, transpiles it for the backend
(``seed_transpiler=0``) and runs it through ``qiskit_ibm_runtime.SamplerV2(mode=backend)``:

    p_s = counts(s) / shots.

A fake backend (``qiskit_ibm_runtime.fake_provider``) or any other local ``BackendV2``
(``AerSimulator``, ``GenericBackendV2``) is simulated on this machine with its noise model; an
``IBMBackend`` (a real IBM account's) runs on the device.  Distributions are memoized in a
``DeviceCache`` per (backend, shots, level, seed, ``N``, marked set, ``r``): a pair already run,
at any ``τ`` marking the same set, costs a lookup.

Reproducibility: the compiled circuit always is (``seed_transpiler=0``).  On a simulated backend
with ``seed``, each pair's counts are a function of ``(seed, N, marked set, r)`` alone (the
simulator is seeded from a ``SeedSequence`` of them), so a rerun in a fresh cache repeats them
whatever order it visits the pairs in; ``seed=None`` draws afresh.  A device's counts are not
reproducible (shot noise and calibration drift are physical); ``seed`` is then not sent
(``describe()["reproducible"]`` is ``False``).  Cost: one sampler job per pair first visited;
the local runtime rebuilds a fake backend's noise model every job (seconds for 133 qubits).
"""

from __future__ import annotations

import hashlib
import math
import threading

import numpy as np

from quantgraph._checks import check_int
from quantgraph._extras import require
from quantgraph.circuits.oracles import grover_circuit
from quantgraph.circuits.resources import check_fits, compile_for

SAMPLER = "qiskit_ibm_runtime.SamplerV2"


class DeviceCache:
    """Host memo of sampled distributions, shared by every ``device_source`` given it:
    ``entries[(setting, N, marked set, r)] = p``; ``jobs`` counts the sampler jobs run and
    ``shots`` the shots they spent."""

    def __init__(self):
        self.entries: dict = {}
        self.jobs = self.shots = 0
        self.lock = threading.RLock()

    def __len__(self) -> int:
        return len(self.entries)

    def clear(self) -> None:
        with self.lock:
            self.entries.clear()
            self.jobs = self.shots = 0


DEVICE_CACHE = DeviceCache()


def _is_device(backend) -> bool:
    """Whether ``backend`` is an IBM device (runs remotely), not a local simulation."""
    try:
        from qiskit_ibm_runtime import IBMBackend
    except ImportError:
        return False
    return isinstance(backend, IBMBackend)


def _backend_identity(backend) -> tuple:
    """What tells backends apart in the memo: type and name, and an ``AerSimulator``'s noise model
    (every ``AerSimulator`` is named ``aer_simulator``)."""
    from qiskit_aer import AerSimulator

    from quantgraph.circuits.noisy import _noise_fingerprint

    noise = _noise_fingerprint(backend.options.noise_model) if isinstance(backend, AerSimulator) else None
    return type(backend).__name__, backend.name, noise


class DeviceSource:
    """``source(costs, τ, r) -> p`` ``(N,)``: the key register's empirical distribution over
    ``shots`` runs of ``grover_circuit(costs, τ, r)`` on ``backend`` through a SamplerV2 (module
    docstring).  Sources with equal settings on the same cache are equal (one compiled search)."""

    def __init__(self, backend, shots: int, optimization_level: int = 1, seed: int | None = None,
                 cache: DeviceCache | None = None):
        from qiskit.providers import BackendV2

        if not isinstance(backend, BackendV2):
            raise TypeError("backend must be a qiskit BackendV2 (an IBM backend, a fake backend such as "
                            "qiskit_ibm_runtime.fake_provider.FakeTorino(), or qiskit_aer.AerSimulator()), "
                            f"got {type(backend).__name__}")
        if cache is not None and not isinstance(cache, DeviceCache):
            raise TypeError(f"cache must be a DeviceCache or None, got {type(cache).__name__}")
        self.backend = backend
        self.shots = check_int("shots", shots, 1)
        self.optimization_level = check_int("optimization_level", optimization_level, 0, 3)
        self.seed = None if seed is None else check_int("seed", seed, 0)
        self.cache = DEVICE_CACHE if cache is None else cache
        self.simulated = not _is_device(backend)
        self.setting = (_backend_identity(backend), self.shots, self.optimization_level, self.seed)

    def __eq__(self, other):
        return isinstance(other, DeviceSource) and self.setting == other.setting and self.cache is other.cache

    def __hash__(self):
        return hash((self.setting, id(self.cache)))

    def __repr__(self):
        where = "simulated locally" if self.simulated else "on the device"
        return (f"DeviceSource({self.backend.name}, {SAMPLER} {where}, shots={self.shots}, "
                f"optimization_level={self.optimization_level}, seed={self.seed})")

    def describe(self) -> dict:
        """What a study records: the sampler, the backend and the settings."""
        return {"source": "device", "sampler": SAMPLER, "backend": self.backend.name,
                "backend_type": type(self.backend).__name__, "simulated": self.simulated, "shots": self.shots,
                "optimization_level": self.optimization_level, "seed": self.seed,
                "reproducible": self.simulated and self.seed is not None}

    def circuit(self, costs, threshold, rotations: int):
        """``grover_circuit(costs, τ, r)`` with the key register measured into ``key``, compiled for the backend."""
        from qiskit import ClassicalRegister

        qc = grover_circuit(costs, threshold, rotations)
        n = qc.metadata["key_qubits"]
        check_fits(qc.num_qubits, self.backend.target, self.backend.name, f"a window of {n} key qubits")
        key = ClassicalRegister(n, "key")
        qc.add_register(key)
        qc.measure(range(n), key)
        return compile_for(qc, self.backend, self.optimization_level)

    def __call__(self, costs, threshold, rotations) -> np.ndarray:
        costs = np.asarray(costs, dtype=np.float64)
        n = int(round(math.log2(costs.size))) if costs.size else 0
        if costs.ndim != 1 or n < 1 or 2**n != costs.size:
            raise ValueError(f"costs must be a 1-D array of 2**n entries (n >= 1), got shape {costs.shape}")
        if np.any(np.isnan(costs)) or math.isnan(threshold):
            raise ValueError("costs and threshold must not be NaN")
        rotations = check_int("rotations", rotations, 0)
        marked = np.packbits(costs < threshold).tobytes()
        key = (self.setting, costs.size, marked, rotations)
        with self.cache.lock:
            if key not in self.cache.entries:
                self.cache.entries[key] = self._sample(self.circuit(costs, threshold, rotations), costs.size,
                                                       self._pair_seed(costs.size, marked, rotations))
            return self.cache.entries[key].copy()

    def _pair_seed(self, size: int, marked: bytes, rotations: int) -> int | None:
        """The simulator's seed for one pair: ``SeedSequence(seed, N, r, digest(marked set))``."""
        if self.seed is None or not self.simulated:
            return None
        digest = int.from_bytes(hashlib.sha256(marked).digest()[:8], "little")
        return int(np.random.SeedSequence([self.seed, size, rotations, digest]).generate_state(1)[0])

    def _sample(self, compiled, size: int, seed: int | None) -> np.ndarray:
        """One SamplerV2 job of ``shots`` runs: ``counts / shots`` over the ``size`` strings."""
        runtime = require("qiskit_ibm_runtime", "hardware", "circuits.device_source (a SamplerV2 run)")
        options = {} if seed is None else {"simulator": {"seed_simulator": seed}}
        result = runtime.SamplerV2(mode=self.backend, options=options).run([compiled], shots=self.shots).result()
        probs = np.zeros(size)
        for index, count in result[0].data.key.get_int_counts().items():
            probs[index] += count
        self.cache.jobs += 1
        self.cache.shots += self.shots
        return probs / self.shots


def device_source(backend, shots: int, optimization_level: int = 1, seed: int | None = None,
                  cache: DeviceCache | None = None) -> DeviceSource:
    """A ``source`` for ``search.engines.LazyTabulated``: each visited ``(τ, r)``'s key-register
    counts on ``backend`` through ``qiskit_ibm_runtime.SamplerV2``, divided by ``shots``, memoized.

    Args:
      backend: a ``BackendV2``: an IBM device, a fake backend (its noise simulated locally) or an
        ``AerSimulator``.
      shots: runs per circuit, an integer ``>= 1``.
      optimization_level: the transpiler's level (0 … 3), ``seed_transpiler=0``.
      seed: an integer ``>= 0`` making simulated counts reproducible, or ``None``; not sent to a device.
      cache: a ``DeviceCache``; ``None``: ``DEVICE_CACHE``, shared across runs, seeds and windows.
    Returns:
      ``DeviceSource`` (``describe()`` names the sampler and the backend).
    """
    return DeviceSource(backend, shots, optimization_level, seed, cache)
