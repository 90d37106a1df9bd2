"""Matplotlib figures from results.

``plot_closed_loops`` draws, for each labelled batch of trajectories
(e.g. ``{"LS": local, "GS": global}``), the mean over seeds of every state
component and of the input, with a ±σ band (paper Figs. 3 and 4).
``plot_precision``, ``plot_query_scaling``, ``plot_warm_start``,
``plot_noise``, ``plot_schedules``, ``plot_resources`` and ``plot_static_graph``
draw the summaries of the studies.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quantgraph._io import atomic_path
from quantgraph._extras import require

require("matplotlib", "plot", "quantgraph's figures")


AGREE = 0.1   # seeds agree when their σ stays within this fraction of the mean trajectory's scale


def plot_closed_loops(batches: dict, state_names, dt: float, path, title: str = "",
                      input_name: str = "u", targets: dict | None = None) -> Path:
    """Write a figure of closed loops over seeds; ``batches`` maps a label to ``(xs, us)`` with
    ``xs`` ``(seeds, T+1, n_x)`` and ``us`` ``(seeds, T, n_u)``; ``dt`` is one step for all or a
    mapping label → step.  A batch whose seeds agree (``seeds_agree``: every series' σ within
    ``AGREE`` of its mean's scale) is drawn as its mean ± σ; one whose seeds split (mirror-image
    swing-ups, a seed that misses) as its median seed, with every other seed faint, since a mean
    ± σ band would describe none of them.  ``targets`` maps a state's index to its target value,
    drawn as a dashed line.  Returns the path."""
    names = list(state_names) + [input_name]
    fig, axes = _subplots(len(names), 1, figsize=(7, 1.9 * len(names)), sharex=True)
    for label, (xs, us) in batches.items():
        xs, us = np.asarray(xs), np.asarray(us)
        held = np.concatenate([us[:, :, 0], us[:, -1:, 0]], axis=1)  # the last input spans to T
        series = [xs[:, :, i] for i in range(xs.shape[2])] + [held]
        agree = seeds_agree(series)
        middle = median_seed(series)
        shown = label if agree or xs.shape[0] == 1 else f"{label}: median of {xs.shape[0]} seeds, the others faint"
        for ax, values, name in zip(axes, series, names):
            step = dt[label] if isinstance(dt, dict) else dt
            time = step * np.arange(values.shape[1])
            drawstyle = "steps-post" if name == input_name else "default"
            if agree:
                mean, std = values.mean(axis=0), values.std(axis=0)
                (line,) = ax.plot(time, mean, label=shown, drawstyle=drawstyle)
                ax.fill_between(time, mean - std, mean + std, alpha=0.25, color=line.get_color(),
                                step="post" if name == input_name else None)
            else:
                (line,) = ax.plot(time, values[middle], label=shown, drawstyle=drawstyle, linewidth=1.8)
                for seed in range(values.shape[0]):
                    if seed != middle:
                        ax.plot(time, values[seed], drawstyle=drawstyle, color=line.get_color(), alpha=0.3,
                                linewidth=0.8)
            ax.set_ylabel(name)
    for i, value in (targets or {}).items():
        axes[i].axhline(value, color="black", linestyle="--", linewidth=0.9, label="target")
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    if title:
        axes[0].set_title(title)
    return _save(fig, path)


def seeds_agree(series) -> bool:
    """Whether mean ± σ describes the seeds of every series (``(seeds, steps)`` arrays): at every
    step σ ≤ ``AGREE``·(the largest |mean| over the steps, or 1e-12)."""
    for values in series:
        values = np.asarray(values, dtype=float)
        scale = max(float(np.max(np.abs(values.mean(axis=0)))), 1e-12)
        if float(np.max(values.std(axis=0))) > AGREE * scale:
            return False
    return True


def median_seed(series) -> int:
    """The seed closest (summed squared distance, every series scaled by its spread) to the
    step-by-step median of the seeds."""
    total = 0.0
    for values in series:
        values = np.asarray(values, dtype=float)
        spread = max(float(np.ptp(values)), 1e-12)
        total = total + np.sum(((values - np.median(values, axis=0)) / spread) ** 2, axis=1)
    return int(np.argmin(total))


def plot_message(message: str, path) -> Path:
    """A figure that only says ``message`` (a result with nothing to draw)."""
    fig, ax = _subplots(figsize=(6, 1.5))
    ax.axis("off")
    ax.text(0.5, 0.5, message, ha="center", va="center")
    return _save(fig, path)


def _subplots(*args, **kwargs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(*args, **kwargs)


def _save(fig, path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return Path(path)


def _positive(xs, ys):
    pts = [(x, y) for x, y in zip(xs, ys) if x is not None and y is not None and y > 0]
    return [x for x, _ in pts], [y for _, y in pts]


def plot_precision(summary: dict, path) -> Path:
    """Left: errors against M; right: the budget view ``ε_c(Q)``, ``ε_q(Q)``."""
    fig, (left, right) = _subplots(1, 2, figsize=(11, 4))
    rows = summary["rows"]
    M = [r["M"] for r in rows]
    for key, label in (("window_error", "ε_w: window error (mean over windows)"),
                       ("error_vs_open_loop", "J − J_open loop"), ("error_vs_continuous_time", "J − J_continuous time")):
        left.semilogy(*_positive(M, [r[key] for r in rows]), "o-", label=label)
    left.semilogy(*_positive(M, [abs(r["error_vs_receding"]) if r["error_vs_receding"] is not None else None
                                 for r in rows]), "s--", label="|J − J_RH| (sign changes)")
    left.set_xlabel("M (bits per control)")
    left.set_ylabel("error")
    left.legend(fontsize=7)
    budget = summary["budget_view"]
    right.loglog(*_positive(budget["budgets"], budget["classical_error"]), "o-", drawstyle="steps-post",
                 label="exhaustive: 4^M evaluations")
    right.loglog(*_positive(budget["budgets"], budget["gas_error"]), "s-", drawstyle="steps-post",
                 label="GroverMin: measured queries")
    right.set_xlabel("budget Q per window (evaluations / queries)")
    right.set_ylabel("best window error ε")
    right.set_title(f"log ε_q ≈ {budget['exponent_fit']['slope']:.2f} · log ε_c", fontsize=9)
    right.legend(fontsize=7)
    return _save(fig, path)


def plot_query_scaling(summary: dict, path) -> Path:
    """Left: receding-horizon queries against T; right: monolithic queries against bits."""
    fig, (left, right) = _subplots(1, 2, figsize=(11, 4))
    rec = summary["receding"]
    T = [r["T"] for r in rec]
    left.errorbar(T, [r["queries_mean"] for r in rec], [r["queries_std"] for r in rec], fmt="o-",
                  label="receding-horizon GroverMin (queries)")
    left.plot(T, [r["exhaustive_evaluations"] for r in rec], "s--", label="receding exhaustive (evaluations)")
    fit = summary["receding_linear_fit"]
    left.plot(T, [fit["intercept"] + fit["slope"] * t for t in T], "k:", label=f"fit, R² = {fit['r2']:.4f}")
    left.set_yscale("log")
    left.set_xlabel("T")
    left.set_ylabel("total per closed loop")
    left.legend(fontsize=7)
    for M in sorted({r["M"] for r in summary["monolithic"]}):
        mono = [r for r in summary["monolithic"] if r["M"] == M]
        right.semilogy([r["bits"] for r in mono], [r["queries_mean"] for r in mono], "o-",
                       label=f"monolithic GroverMin, M={M}")
        dp = [d for d in summary["dp"] if d["M"] == M and d["evaluations"]]
        right.semilogy([d["M"] * d["T"] for d in dp], [d["evaluations"] for d in dp], "^--",
                       label=f"DP evaluations, M={M}")
    bits = sorted({r["bits"] for r in summary["monolithic"]})
    right.semilogy(bits, [2.0**n for n in bits], "k:", label="exhaustive 2^n")
    right.set_xlabel("n = M·T bits")
    right.set_ylabel("queries / evaluations")
    right.legend(fontsize=7)
    return _save(fig, path)


def plot_warm_start(summary: dict, path) -> Path:
    """Global-stage queries (mean ± σ) per threshold policy, with and without the local stage."""
    fig, ax = _subplots(1, 1, figsize=(7, 3.5))
    rows = summary["rows"]
    labels = [f"{r['policy']}\n{'+ local' if r['local'] else 'no local'}" for r in rows]
    ax.bar(range(len(rows)), [r["queries_mean"] for r in rows], yerr=[r["queries_std"] for r in rows])
    ax.set_xticks(range(len(rows)), labels, fontsize=8)
    ax.set_ylabel("global-stage queries per closed loop")
    return _save(fig, path)


def plot_noise(summary: dict, path) -> Path:
    """GroverMin's success against the two-qubit error rate: Aer gate noise and the JAX model."""
    fig, ax = _subplots(1, 1, figsize=(6, 3.5))
    rows = summary["rows"]
    p2 = [max(r["p2"], 1e-4) for r in rows]
    ax.semilogx(p2, [r["aer_success"] for r in rows], "o-", label="Aer, depolarizing gates")
    ax.semilogx(p2, [r["jax_success"] for r in rows], "s--", label="JAX global depolarizing")
    ax.set_xlabel("p₂ (p = 0 drawn at 1e-4)")
    ax.set_ylabel("P(GroverMin finds the minimum)")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_schedules(summary: dict, path) -> Path:
    """GroverMin's success and queries/√N against n, one line per growth schedule."""
    fig, (left, right) = _subplots(1, 2, figsize=(10, 3.5))
    for label in dict.fromkeys(r["label"] for r in summary["rows"]):
        rows = [r for r in summary["rows"] if r["label"] == label]
        left.plot([r["n"] for r in rows], [r["success"] for r in rows], "o-", label=label)
        right.plot([r["n"] for r in rows], [r["queries_per_sqrt_N"] for r in rows], "o-", label=label)
    left.set_ylabel("P(true minimum returned)")
    right.set_ylabel("mean queries / √N")
    for ax in (left, right):
        ax.set_xlabel("n (bits)")
        ax.legend(fontsize=7)
    return _save(fig, path)


def plot_resources(summary: dict, path) -> Path:
    """Two-qubit gates of one Grover iteration against the key qubits, per problem and ``M``."""
    fig, ax = _subplots(1, 1, figsize=(6, 3.5))
    for problem, M in dict.fromkeys((r["problem"], r["M"]) for r in summary["rows"]):
        rows = [r for r in summary["rows"] if (r["problem"], r["M"]) == (problem, M)]
        ax.semilogy(*_positive([r["key_qubits"] for r in rows], [r["two_qubit_gates"] for r in rows]), "o-",
                    label=f"{problem} ({rows[0]['oracle']} oracle), M={M}")
    ax.set_xlabel("key qubits n = M·N_c")
    ax.set_ylabel("two-qubit gates per iteration")
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_static_graph(summary: dict, path) -> Path:
    """Table I: every path's cost, the local stage's threshold ``τ₀`` and the optimum."""
    paths, tau = summary["paths"], summary["local_cost"]
    colors = ["tab:green" if p["cost"] == summary["exact_cost"] else "tab:gray" if p["cost"] > tau else "tab:blue"
              for p in paths]
    fig, ax = _subplots(figsize=(7, 3.5))
    ax.barh(range(len(paths)), [p["cost"] for p in paths], color=colors)
    ax.set_yticks(range(len(paths)), [p["path"] for p in paths], fontsize=8)
    ax.axvline(tau, color="k", linestyle="--", label=f"τ₀ = {tau:g} (local stage)")
    ax.set_xlabel("path cost (grey: pruned by τ₀, green: optimum)")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_graph_scaling(summary: dict, path) -> Path:
    """Study ``graphs``: per family, the walks' queries against Dijkstra's and A*'s edges relaxed
    (top) and their optimality gap (middle), both against the nodes; bottom: monolithic GroverMin's
    queries against DP's evaluations and the paths on the DAG families."""
    families = sorted({r["family"] for r in summary["receding"]})
    fig, axes = _subplots(3, max(2, len(families)), figsize=(5 * max(2, len(families)), 11), squeeze=False)
    styles = {"zero": "o", "euclidean": "s", "alt": "^"}
    colours = {"zero": "C0", "euclidean": "C1", "alt": "C2"}
    dashes = {1: "-", 2: "--", 3: "-.", 4: ":"}
    for column, family in enumerate(families):
        work, gap = axes[0, column], axes[1, column]
        rows = [r for r in summary["receding"] if r["family"] == family]
        for h in styles:
            for k in sorted({r["N_c"] for r in rows}):
                line = sorted((r for r in rows if r["heuristic"] == h and r["N_c"] == k), key=lambda r: r["nodes"])
                if not line:
                    continue
                nodes = [r["graph_nodes"] for r in line]
                style = dict(marker=styles[h], color=colours[h], linestyle=dashes.get(k, "-"), lw=1)
                work.loglog(nodes, [r["queries"] + r["local_queries"] for r in line], label=f"walk, h={h}, N_c={k}",
                            **style)
                gap.semilogx(nodes, [100 * r["relative_gap"] for r in line], label=f"h={h}, N_c={k}", **style)
        for method, style in (("dijkstra", "k-"), ("astar-euclidean", "C1-"), ("astar-alt", "C2-")):
            line = sorted((c for c in summary["classical"] if c["family"] == family and c["method"] == method),
                          key=lambda c: c["nodes"])
            if line:
                work.loglog([c["graph_nodes"] for c in line], [c["relaxed"] for c in line], style, lw=3, alpha=0.5,
                            label=f"{method} (edges relaxed)")
        work.set_title(family)
        work.set_ylabel("queries / edges relaxed")
        gap.set_ylabel("gap above the optimum (%)")
        gap.set_xlabel("nodes")
        work.legend(fontsize=5, ncol=2)
        gap.legend(fontsize=5, ncol=2)
    for column in range(axes.shape[1]):
        axes[2, column].axis("off")
    for column, family in enumerate(sorted({m["family"] for m in summary["monolithic"]})[:axes.shape[1]]):
        ax = axes[2, column]
        ax.axis("on")
        rows = sorted((m for m in summary["monolithic"] if m["family"] == family), key=lambda m: m["nodes"])
        searched = [m for m in rows if m["queries"] is not None]
        ax.semilogy([m["nodes"] for m in searched], [m["queries"] + m["local_queries"] for m in searched], "o-",
                    label="monolithic GroverMin queries")
        ax.semilogy([m["nodes"] for m in rows], [m["dp_evaluations"] for m in rows], "^--", label="DP evaluations")
        ax.semilogy([m["nodes"] for m in rows], [2.0 ** m["log2_paths"] for m in rows], "k:", label="paths P")
        ax.semilogy([m["nodes"] for m in rows], [2.0 ** (m["log2_paths"] / 2) for m in rows], "k-", lw=0.5,
                    label="√P")
        ax.set_title(f"monolithic, {family}")
        ax.set_xlabel("nodes")
        ax.legend(fontsize=7)
    return _save(fig, path)
