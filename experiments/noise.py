"""GroverMin under noise: the JAX global-depolarizing model beside Aer gate noise.

Run: `python experiments/noise.py [--keys 1000] [--out experiments/results]`.

Window: the paper's double integrator at t = 0 with M = 2, N_c = 2 (4 bits),
lookup oracle.  For each two-qubit depolarizing rate ``p₂`` (one-qubit rate
``p₂/10``) Aer's density-matrix simulator gives the outcome distribution of
every ``(τ, r)``; GroverMin samples them (``engine="tabulated"``).  The JAX
model uses one fidelity per Grover iteration, ``f = (1 − p₁)^{g₁} (1 − p₂)^{g₂}``
with ``g₁, g₂`` the gate counts of one transpiled iteration.  Writes
``noise.json`` and ``noise.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import quantgraph as qg
from quantgraph._io import write_text_atomic
from quantgraph.cli import positive_int
from quantgraph import circuits
from quantgraph.gas import GasConfig, grover_min_traced

ROOT = Path(__file__).resolve().parents[1]
RATES = (0.0, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)


def window_costs() -> np.ndarray:
    problem = qg.double_integrator_problem(bits=2)
    return np.asarray(qg.window_costs(problem, problem.x0, 0, 2))


def gate_counts(costs) -> tuple[int, int]:
    """One- and two-qubit gates of one Grover iteration (lookup oracle + diffusion)."""
    from qiskit import QuantumCircuit, transpile

    n = int(np.log2(costs.size))
    it = QuantumCircuit(n)
    it.compose(circuits.lookup_oracle(costs, np.median(costs)), range(n), inplace=True)
    it.compose(circuits.diffusion(n), range(n), inplace=True)
    ops = transpile(it, basis_gates=["cx", "rz", "sx", "x"], optimization_level=1, seed_transpiler=0).count_ops()
    return int(sum(v for k, v in ops.items() if k != "cx")), int(ops.get("cx", 0))


def _marked_mass(costs, table, fidelity) -> dict:
    """P(marked) after r = 1, 2 iterations with only the minimum marked (t = 1), Aer vs model."""
    tau = np.unique(costs)[1]
    k = int(np.searchsorted(np.asarray(table.thresholds), tau))
    marked = costs < tau
    out = {}
    for r in (1, 2):
        out[f"aer_marked_r{r}"] = float(np.asarray(table.probs)[k, r][marked].sum())
        out[f"jax_marked_r{r}"] = float(np.asarray(
            qg.outcome_probabilities(costs, tau, r, fidelity=max(fidelity, 1e-12)))[marked].sum())
    return out


def run(keys: int) -> list[dict]:
    costs = window_costs()
    g1, g2 = gate_counts(costs)
    best = float(costs.min())
    batch = jax.random.split(jax.random.key(0), keys)
    rows = []
    for p2 in RATES:
        p1 = p2 / 10
        table = circuits.tabulate(costs, costs, noise_model=circuits.depolarizing_noise(p1, p2) if p2 else None)
        aer = jax.vmap(lambda k: grover_min_traced(jnp.asarray(costs), k, jnp.inf,
                                                   GasConfig(engine="tabulated"), table))(batch)
        fidelity = (1 - p1) ** g1 * (1 - p2) ** g2
        model = jax.vmap(lambda k: grover_min_traced(jnp.asarray(costs), k, jnp.inf,
                                                     GasConfig(fidelity=max(fidelity, 1e-12))))(batch)
        rows.append({
            "p2": p2, "p1": p1, "fidelity_per_iteration": fidelity,
            "aer_success": float(np.mean(np.asarray(aer.cost) == best)),
            "aer_queries": float(np.mean(aer.queries)),
            "jax_success": float(np.mean(np.asarray(model.cost) == best)),
            "jax_queries": float(np.mean(model.queries)),
            **_marked_mass(costs, table, fidelity),
        })
        print(rows[-1], flush=True)
    return rows, g1, g2


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--keys", type=positive_int, default=1000, help="GroverMin runs per rate (default 1000)")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows, g1, g2 = run(args.keys)
    for name, text in (("noise.json", json.dumps({"gates_1q": g1, "gates_2q": g2, "rows": rows}, indent=2)),
                       ("noise.md", "\n".join(
                           [f"One Grover iteration: {g1} one-qubit and {g2} two-qubit gates; {args.keys} "
                            "GroverMin runs per rate on a 4-bit double-integrator window.", "",
                            "| p₂ (p₁ = p₂/10) | f per iteration | Aer success | Aer queries | "
                            "JAX model success | JAX model queries | P(min) r=1 Aer / model | "
                            "P(min) r=2 Aer / model |", "|---|---|---|---|---|---|---|---|"]
                           + [f"| {r['p2']:g} | {r['fidelity_per_iteration']:.3f} | {r['aer_success']:.3f} | "
                              f"{r['aer_queries']:.1f} | {r['jax_success']:.3f} | {r['jax_queries']:.1f} | "
                              f"{r['aer_marked_r1']:.3f} / {r['jax_marked_r1']:.3f} | "
                              f"{r['aer_marked_r2']:.3f} / {r['jax_marked_r2']:.3f} |"
                              for r in rows]) + "\n")):
        write_text_atomic(args.out / name, text)
    print((args.out / "noise.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
