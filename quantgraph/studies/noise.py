"""Study ``noise``: GroverMin on Aer's noisy distributions beside the JAX depolarizing model.

``engine="tabulated"`` samples Aer density-matrix distributions under a
gate-noise model; the JAX model is global depolarizing noise with the circuit's
fidelity, on a 4-bit double-integrator window.
"""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph.model.examples import double_integrator_problem
from quantgraph.search.gas import GasConfig, grover_min_traced
from quantgraph.studies.common import Study, markdown_table, seed_keys

NOISE_RATES = (0.0, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)


def _noise_grid(quick: bool) -> list[dict]:
    rates, seeds = ((0.0, 1e-1), range(50)) if quick else (NOISE_RATES, range(1000))
    return [{"p2": p2, "seed": s} for p2 in rates for s in seeds]


@functools.lru_cache(maxsize=1)
def _noise_window() -> np.ndarray:
    from quantgraph.window.rollout import window_costs

    problem = double_integrator_problem(bits=2)
    return np.asarray(window_costs(problem, problem.x0, 0, 2))


@functools.lru_cache(maxsize=1)
def noise_gate_counts() -> tuple[int, int]:
    """One- and two-qubit gates of one Grover iteration (lookup oracle + diffusion) on the noise window."""
    from qiskit import QuantumCircuit, transpile

    from quantgraph import circuits

    costs = _noise_window()
    n = int(np.log2(costs.size))
    it = QuantumCircuit(n)
    it.compose(circuits.lookup_oracle(costs, np.median(costs)), range(n), inplace=True)
    it.compose(circuits.diffusion(n), range(n), inplace=True)
    ops = transpile(it, basis_gates=["cx", "rz", "sx", "x"], optimization_level=1, seed_transpiler=0).count_ops()
    return int(sum(v for k, v in ops.items() if k != "cx")), int(ops.get("cx", 0))


@functools.lru_cache(maxsize=None)
def _noise_table(p2: float):
    from quantgraph import circuits

    costs = _noise_window()
    noise = circuits.depolarizing_noise(p2 / 10, p2) if p2 else None
    return circuits.tabulate(costs, costs, noise_model=noise)


def _noise_fidelity(p2: float) -> float:
    g1, g2 = noise_gate_counts()
    return max((1 - p2 / 10) ** g1 * (1 - p2) ** g2, 1e-12)


def _noise_evaluate(config: dict, seeds: list) -> list[dict]:
    p2 = float(config["p2"])
    costs = jnp.asarray(_noise_window())
    best = float(costs.min())
    table = _noise_table(p2)
    keys = seed_keys(seeds)
    aer = jax.vmap(lambda k: grover_min_traced(costs, k, jnp.inf, GasConfig(engine="tabulated"), table))(keys)
    model = jax.vmap(lambda k: grover_min_traced(costs, k, jnp.inf, GasConfig(fidelity=_noise_fidelity(p2))))(keys)
    return [{"aer_success": bool(aer.cost[i] == best), "aer_queries": int(aer.queries[i]),
             "jax_success": bool(model.cost[i] == best), "jax_queries": int(model.queries[i])}
            for i in range(len(seeds))]


def _noise_summarize(rows: list) -> dict:
    from quantgraph.search.grover import outcome_probabilities

    costs = _noise_window()
    g1, g2 = noise_gate_counts()
    tau = np.unique(costs)[1]  # only the minimum marked
    marked = costs < tau
    table = []
    for p2 in sorted({c["p2"] for c, _ in rows}):
        rs = [r for c, r in rows if c["p2"] == p2]
        aer = _noise_table(p2)
        probs = np.asarray(aer.probs)[int(np.searchsorted(np.asarray(aer.thresholds), tau))]
        row = {"p2": p2, "p1": p2 / 10, "fidelity_per_iteration": _noise_fidelity(p2), "keys": len(rs)}
        for engine in ("aer", "jax"):
            row[f"{engine}_success"] = float(np.mean([r[f"{engine}_success"] for r in rs]))
            row[f"{engine}_queries"] = float(np.mean([r[f"{engine}_queries"] for r in rs]))
        for r in (1, 2):
            row[f"aer_marked_r{r}"] = float(probs[r][marked].sum())
            row[f"jax_marked_r{r}"] = float(np.asarray(outcome_probabilities(
                costs, tau, r, fidelity=_noise_fidelity(p2)))[marked].sum())
        table.append(row)
    worst = max(abs(r["aer_success"] - r["jax_success"]) for r in table)
    conclusion = (f"Noise (4-bit double-integrator window, {g1} one- and {g2} two-qubit gates per iteration): "
                  f"GroverMin's success on Aer's depolarized circuits and under the JAX global-depolarizing "
                  f"model differ by at most {worst:.3f} over p₂ = {table[0]['p2']:g}…{table[-1]['p2']:g}; success "
                  f"falls from {table[0]['aer_success']:.3f} to {table[-1]['aer_success']:.3f} (Aer).")
    return {"gates_1q": g1, "gates_2q": g2, "rows": table, "conclusion": conclusion}


def _noise_table_md(summary: dict) -> str:
    return markdown_table(["p₂ (p₁ = p₂/10)", "f per iteration", "Aer success", "Aer queries", "JAX model success",
                      "JAX model queries", "P(min) r=1 Aer / model", "P(min) r=2 Aer / model"],
                     [[r["p2"], r["fidelity_per_iteration"], r["aer_success"], r["aer_queries"], r["jax_success"],
                       r["jax_queries"], f"{r['aer_marked_r1']:.3f} / {r['jax_marked_r1']:.3f}",
                       f"{r['aer_marked_r2']:.3f} / {r['jax_marked_r2']:.3f}"] for r in summary["rows"]])


def _noise_figure(summary: dict, path: Path) -> Path:
    from quantgraph.studies.plotting import plot_noise

    return plot_noise(summary, path)


NOISE_FIELDS = {"aer_success": "bool", "aer_queries": "int", "jax_success": "bool", "jax_queries": "int"}

STUDY = Study("noise", _noise_grid, _noise_evaluate, _noise_summarize, lambda config, n: 2**4 * 8 * n,
              _noise_table_md, _noise_figure, lambda cell: NOISE_FIELDS, batch=1000)
