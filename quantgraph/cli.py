"""The ``quantgraph`` command.

  quantgraph demo                      the double integrator, paper config, 10 seeds: a summary
                                       table, verdicts against Fig. 3 under both readings of the
                                       local stage, and a figure of both with the target
  quantgraph run PROBLEM [options]     static-graph | double-integrator | cart-pole; the
                                       paper's readings: --model, --dt, --horizon,
                                       --local-lookahead, --no-window-terminal,
                                       --prediction-horizon; --time-budget SECONDS
  quantgraph verify [--max-qubits N]   Aer circuits against the JAX engines
  quantgraph solve-qubo FILE.lp        GroverMin on an LP file's QUBO (--json, --seed, --engine)
  quantgraph study NAME [--quick]      fidelity | precision | precision-cart-pole | queries |
                                       warm-start | noise | cart-pole | gas-schedules |
                                       resources | static-graph | double-integrator |
                                       learning | graphs | hardware | classical | feedback: a resumable
                                       sweep into --out
                                       (NAME.jsonl, .json, .md, .png); --seeds N for cart-pole, gas-schedules,
                                       static-graph and double-integrator; --scheduler
                                       local:N | tcp://HOST:PORT runs the cells on Dask

Bad input (including an --out that is empty, a file or cannot be written, an output file
that is a folder, a value outside an option's range, a count of seeds or cells that does not fit
in memory, a --scheduler address where no Dask scheduler answers or whose scheduler has no
workers, all checked before any work) and a results file another sweep is writing (or another
study wrote) exit with code 2 and one line on stderr; a failed write (a full disk) exits with
code 1 and one line.  JSON output is strict (NaN is null).  Compiled programs are kept in the
user's cache folder (quantgraph.cache; QUANTGRAPH_CACHE_DIR moves it, QUANTGRAPH_CACHE_DIR=off turns
it off), and every run reports its wall and compile time.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from quantgraph._io import file_path, folder_path, given_path, json_text, unwritable, write_text_atomic
from quantgraph.solver.config import LOOKAHEADS, POLICIES
from quantgraph.model.systems import CART_POLE_MODELS as MODELS

STATE_NAMES = {"double-integrator": ("q [m]", "q̇ [m/s]"),
               "cart-pole": ("q [m]", "θ [rad]", "q̇ [m/s]", "θ̇ [rad/s]")}
# options of `run` that the static graph has no use for, and those only the cart pole has
TRAJECTORY_OPTIONS = ("dt", "horizon", "model", "local_lookahead", "prediction_horizon")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line on stderr, exit code 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def number_in(low, high=math.inf, what: str | None = None, kind=int, above: bool = False):
    """An argparse type: a finite ``kind`` (``int`` or ``float``) ``x`` with ``low ≤ x ≤ high``
    (``above``: ``low < x``); ``what`` names it in the message (default: an integer, a number)."""
    show = (lambda x: f"{x:g}") if kind is float else str
    bounds = (f"in {show(low)} … {show(high)}" if high < math.inf
              else f"{'>' if above else '≥'} {show(low)}" + (" and finite" if kind is float else ""))
    wanted = f"expected {what or ('an integer' if kind is int else 'a number')} {bounds}"

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{wanted}, got {text!r}") from None
        if not ((low < value) if above else (low <= value)) or not value <= high or value == math.inf:
            raise argparse.ArgumentTypeError(f"{wanted}, got {text}")   # NaN fails too
        return value
    return parse


positive_int = number_in(1)
positive_int.__doc__ = "An argparse type: an integer ≥ 1."
seed_int = number_in(0, 2**32 - 1, "an integer seed")
seed_int.__doc__ = "An argparse type: an integer seed in 0 … 2³² − 1."
_seconds = number_in(0, what="a time budget in seconds", kind=float, above=True)


def time_budget(text: str) -> float:
    """An argparse type for ``--time-budget``: seconds ``> 0``, or ``inf``/``none`` for no limit (``math.inf``)."""
    return math.inf if text.strip().lower() in ("inf", "none") else _seconds(text)


def output_folder(text: str) -> Path:
    """An argparse type for ``--out``: a path, not empty or blank (``Path('')`` is the current
    folder); what is there (a file, no permission) is ``check_output_folder``'s to refuse."""
    try:
        return given_path(text, "--out")
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("--out ")) from None


def _progress(total: int, enabled: bool, desc: str):
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="seed", file=sys.stderr)
    return bar.update, bar.close


def _run(problem: str, seeds: int, policy: str, out: Path | None, show_progress: bool, stem: str | None = None,
         **options):
    """One paper experiment; ``options`` are the readings (``dt``, ``horizon``, ``model``,
    ``local_lookahead``, ``window_terminal``, ``prediction_horizon``; ``None``: the default);
    with ``out``, ``<stem>.json`` and ``<stem>.png`` (``stem`` defaults to ``problem``).  The
    summary carries ``wall_seconds``, ``compile_seconds`` and ``compilation_cache``."""
    from quantgraph.cache import timed_compilation

    options = {k: v for k, v in options.items() if v is not None}
    with timed_compilation() as spent:
        summary, arrays = _run_paper(problem, seeds, policy, show_progress, options)
    summary.update(spent, compilation_cache=_cache_in_use())
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        stem = stem or problem
        if arrays:
            from quantgraph.studies.paper import FIG3_TARGET
            from quantgraph.studies.plotting import plot_closed_loops

            figure = plot_closed_loops(arrays, STATE_NAMES[problem], summary["dt"], out / f"{stem}.png",
                                       title=_figure_title(summary),
                                       targets=dict(enumerate(FIG3_TARGET)) if problem == "double-integrator" else None)
            summary["figure"] = str(figure)
        _write_json(out / f"{stem}.json", summary)
    return summary


def _figure_title(summary: dict) -> str:
    """A run's figure title: the problem, its step and seeds, and the readings of the paper it used."""
    head = f"{summary['problem']}, dt = {summary['dt']}, {summary['seeds']} seeds"
    if summary["problem"] == "cart-pole":
        return f"{head}; model {summary['model']}"
    if "script_local_final_state_mean" in summary:   # the demo: both readings of the local stage
        return f"{head}\nLS under both readings of the local stage; GS after the text's"
    reading = "the script's (next-stage)" if summary.get("local_lookahead") == "next-stage" else "the text's (terminal P)"
    return f"{head}\nLS under {reading} reading of the local stage"


def _run_paper(problem: str, seeds: int, policy: str, show_progress: bool, options: dict):
    """``studies.paper``'s run of ``problem``: ``(summary, {label: (xs, us)})``."""
    from quantgraph.studies import paper

    update, close = _progress(seeds, show_progress, problem)
    try:
        if problem == "static-graph":
            return paper.run_static_graph(seeds, progress=update, **{k: v for k, v in options.items() if k == "gas"})
        if problem == "double-integrator" and options.pop("both_local_readings", False):
            return paper.run_double_integrator_both_readings(seeds, progress=update, policy=policy, **options)
        if problem == "double-integrator":
            return paper.run_double_integrator(seeds, policy, progress=update, **options)
        return paper.run_cart_pole(seeds, policy, progress=update, **options)
    finally:
        close()


def _cache_in_use() -> str | None:
    """The persistent compilation cache's folder, or None when it is off."""
    import jax

    return jax.config.jax_compilation_cache_dir or None


def _write_json(path: Path, data) -> None:
    write_text_atomic(path, json_text(data, indent=2))


def check_output_folder(out: Path | None, files: tuple[str, ...] = ()) -> None:
    """Refuse, before any work, an ``--out`` that is not a folder this process can write in, or
    whose output ``files`` (names in it) are folders or other non-files."""
    if out is None:
        return
    out = folder_path(out, "--out")
    for name in files:
        file_path(out / name, "output file")
    problem = unwritable(out)
    if problem is not None:
        raise ValueError(f"--out {out} cannot be written: {problem}")


def _print_table(summary: dict) -> None:
    width = max(len(k) for k in summary)
    for key, value in summary.items():
        if key in ("per_seed", "wall_seconds", "compile_seconds", "compilation_cache"):   # _print_timing's
            continue
        if key == "paths":
            for row in value:
                print(f"{'path':<{width}}  {row['path']:<18} {row['cost']:g}")
            continue
        if isinstance(value, float):
            value = f"{value:.6g}"
        elif isinstance(value, list):
            value = "[" + ", ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in value) + "]"
        elif isinstance(value, dict):
            value = ", ".join(f"{k} {v}" for k, v in value.items())
        print(f"{key:<{width}}  {value}")


def _cmd_demo(args) -> int:
    check_output_folder(args.out, ("double-integrator.json", "double-integrator.png"))
    summary = _run("double-integrator", args.seeds, "shifted", args.out, sys.stderr.isatty(), both_local_readings=True)
    print(f"QuantGraph on the paper's double integrator ({args.seeds} seeds): local stage M=10, "
          f"global stage M=6, N_c=2, policy 'shifted'. The summary is the text's reading of the local stage "
          f"(terminal P); the local stage is also run under the script's (next-stage), Fig. 3's curve, and the "
          f"figure shows both.\n")
    _print_table(summary)
    _print_verdicts(summary)
    _print_timing(summary)
    return 0


def _print_timing(summary: dict) -> None:
    """How long the run took and how much of it was compiling, and where compiled programs are kept."""
    cache = summary.get("compilation_cache")
    print(f"\n{summary['wall_seconds']:.1f} s, of which {summary['compile_seconds']:.1f} s compiling "
          + (f"(compiled programs are kept in {cache}; QUANTGRAPH_CACHE_DIR=off turns that off)" if cache
             else "(the compilation cache is off)"))


def _print_verdicts(summary: dict) -> None:
    """The run's verdict lines: each of the paper's claims it covers, the paper's value, ours, match."""
    from quantgraph.studies.paper import verdict_lines

    print("\nAgainst the paper:")
    for line in verdict_lines(summary):
        print("  " + line)


def _cmd_run(args) -> int:
    given = [name for name in TRAJECTORY_OPTIONS if getattr(args, name) is not None]
    if not args.window_terminal:
        given.append("no_window_terminal")
    if args.problem == "static-graph" and given:
        raise ValueError(f"--{given[0].replace('_', '-')} applies to double-integrator and cart-pole, "
                         "not to the static graph")
    if args.problem == "double-integrator" and args.model is not None:
        raise ValueError(f"--model applies to the cart pole only (choose from {', '.join(MODELS)}); "
                         "the double integrator has one model")
    if args.problem == "cart-pole" and args.local_lookahead not in (None, "terminal"):
        raise ValueError(f"--local-lookahead {args.local_lookahead} needs a local stage, and the cart pole's "
                         "paper configuration has none")
    if args.prediction_horizon is not None:
        from quantgraph.studies.paper import CART_POLE_PAPER

        horizon = args.horizon or (12 if args.problem == "double-integrator" else CART_POLE_PAPER["horizon"])
        if args.prediction_horizon > horizon:
            raise ValueError(f"--prediction-horizon {args.prediction_horizon} is past the horizon T={horizon} "
                             f"(--horizon): a window ends at min(t + N_P, T), so N_P is at most T")
    if args.problem == "cart-pole" and args.dt is None:
        from quantgraph.studies.paper import CART_POLE_FIGURE_DT, CART_POLE_PAPER

        outputs = [f"cart-pole-dt{dt}{suffix}" for dt in (CART_POLE_PAPER["dt"], CART_POLE_FIGURE_DT)
                   for suffix in (".json", ".png")] + ["cart-pole.json"]
    else:
        outputs = [f"{args.problem}.json"] + ([f"{args.problem}.png"] if args.problem != "static-graph" else [])
    check_output_folder(args.out, tuple(outputs))   # every output file, before any work
    options = {name: getattr(args, name) for name in TRAJECTORY_OPTIONS}
    if args.bits is not None:
        if args.problem != "double-integrator":
            raise ValueError(f"--bits applies to the double integrator only, not to {args.problem} (the cart "
                             "pole's bits are the paper's 5 then 7; its windows roll out through a state box)")
        options["global_bits"] = args.bits
    if args.max_queries is not None or args.engine is not None:
        from quantgraph.search.gas import GasConfig

        options["gas"] = GasConfig(engine=args.engine or "analytic", max_queries=args.max_queries)
    if args.problem != "static-graph":
        options["window_terminal"] = args.window_terminal
        if args.time_budget is not None:
            options["time_budget"] = None if args.time_budget == math.inf else args.time_budget
    elif args.time_budget is not None:
        raise ValueError("--time-budget applies to the closed loops (double-integrator, cart-pole); the static "
                         "graph's searches have their engines' own budgets")
    progress = sys.stderr.isatty() and not args.json
    if args.problem == "cart-pole" and args.dt is None:
        # the script file's step and the figure's: the paper leaves it open, so report both
        from quantgraph.studies.paper import CART_POLE_FIGURE_DT, CART_POLE_PAPER

        runs = [_run(args.problem, args.seeds, args.policy, args.out, progress, f"cart-pole-dt{dt}",
                     **{**options, "dt": dt}) for dt in (CART_POLE_PAPER["dt"], CART_POLE_FIGURE_DT)]
        summary = {"problem": "cart-pole", "runs": runs,
                   "swung_up_fraction_by_dt": {str(r["dt"]): r["swung_up_fraction"] for r in runs},
                   **{k: sum(r[k] for r in runs) for k in ("wall_seconds", "compile_seconds")},
                   "compilation_cache": _cache_in_use()}
        if args.out is not None:
            _write_json(args.out / "cart-pole.json", summary)
    else:
        summary = _run(args.problem, args.seeds, args.policy, args.out, progress, **options)
    if args.json:
        from quantgraph.studies.paper import paper_verdicts

        print(json_text({**summary, "paper_verdicts": paper_verdicts(summary)}))
    elif "runs" in summary:
        for label, run in zip(("the script file's step", "the figure's step"), summary["runs"]):
            print(f"cart pole, dt = {run['dt']} ({label}): swung up in {run['swung_up_fraction']:.0%} of seeds\n")
            _print_table(run)
            print()
        _print_verdicts(summary)
        _print_timing(summary)
    else:
        _print_table(summary)
        _print_verdicts(summary)
        _print_timing(summary)
    return 0


def _cmd_verify(args) -> int:
    from quantgraph.circuits import verify_instances

    rows = []
    for row in verify_instances(max_qubits=args.max_qubits):
        rows.append(row)
        if not args.json:
            print(f"{row['instance']:<62} {row['qubits']:>3} qubits  max|Δp| {row['max_abs_dp']:.1e}  "
                  f"{'pass' if row['passed'] else 'FAIL'}  ({row['seconds']:.1f} s)", flush=True)
    if args.json:
        print(json_text({"instances": rows, "passed": all(r["passed"] for r in rows)}))
    if not rows:
        print(f"quantgraph verify: error: no instance fits in --max-qubits {args.max_qubits}", file=sys.stderr)
        return 2
    return 0 if all(r["passed"] for r in rows) else 1


def _cmd_study(args) -> int:
    from quantgraph.studies import STUDIES, run_study
    from quantgraph.studies.sweeps import check_cells

    stem = f"{args.name}-quick" if args.quick else args.name
    check_output_folder(args.out, tuple(f"{stem}{suffix}" for suffix in (".jsonl", ".json", ".md", ".png")))
    if args.seeds is not None and STUDIES[args.name].seeds is not None:   # before a cluster starts
        configurations = len(STUDIES[args.name].grid(args.quick, 1))
        check_cells(stem, configurations * args.seeds, configurations)
    progress = sys.stderr.isatty() and not args.json
    if args.scheduler is None:
        summary = run_study(args.name, args.out, quick=args.quick, progress=progress, seeds=args.seeds)
    else:
        from quantgraph.studies import cluster

        cluster.parse_scheduler(args.scheduler)   # a bad address is refused before a cluster starts
        # an address must answer as a Dask scheduler, and have a worker, within CONNECT_TIMEOUT (10 s)
        with cluster.dask_executor(args.scheduler, timeout=cluster.CONNECT_TIMEOUT) as executor:
            summary = run_study(args.name, args.out, quick=args.quick, progress=progress, seeds=args.seeds,
                                executor=executor)
    if args.json:
        print(json_text(summary))
    else:
        if "note" in summary:
            print(summary["note"] + "\n")
        print(summary["conclusion"])
        print(f"\ncells: {args.out / (stem + '.jsonl')}; summary: {args.out / (stem + '.json')}, "
              f"{args.out / (stem + '.md')}; figure: {summary['figure']}")
    return 0


EXACT_MAX_BITS = 24   # solve-qubo also enumerates every string up to this size


def _cmd_solve_qubo(args) -> int:
    import jax

    from quantgraph.interop import read_lp
    from quantgraph.search.gas import GasConfig, exact_minimum, grover_min

    program = read_lp(args.file)
    n = len(program.names)
    config = GasConfig(engine=args.engine)
    result = jax.device_get(grover_min(program.qubo, jax.random.key(args.seed), config=config))
    index, cost = int(result.index), float(result.cost)
    summary = {"file": str(args.file), "variables": n, "sense": "maximize" if program.maximize else "minimize",
               "engine": args.engine, "seed": args.seed, "best": program.assignment(index),
               "objective": program.objective(cost), "queries": int(result.queries), "rounds": int(result.rounds),
               "streamed": bool(result.streamed), "exact_optimum": None, "optimal": None, "exact_best": None}
    if n <= EXACT_MAX_BITS:   # enumerated by the kernel that costed the search: optimal iff the numbers agree
        exact = exact_minimum(program.qubo, result)
        summary.update(exact_optimum=program.objective(exact.cost), optimal=exact.optimal,
                       exact_best=program.assignment(exact.index))
    if args.json:
        print(json_text(summary))
        return 0
    assignment = " ".join(f"{k}={v}" for k, v in summary["best"].items())
    print(f"{args.file}: {n} binary variables, {summary['sense']}")
    print(f"GroverMin ({args.engine}, seed {args.seed}): objective {summary['objective']:g} after "
          f"{summary['queries']} oracle queries in {summary['rounds']} rounds (a round draws r Grover "
          "iterations at random, 0 … m−1, and measures once: a round of r = 0 queries nothing, so rounds can "
          "outnumber queries)")
    print(f"best string: {assignment}")
    if summary["exact_optimum"] is not None:
        print(f"exact optimum by enumerating all 2^{n} strings: {summary['exact_optimum']:g} "
              f"({'found' if summary['optimal'] else 'missed'})")
    else:
        print(f"exact optimum: not enumerated (more than {EXACT_MAX_BITS} variables)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``quantgraph`` argument parser: its commands and options (``quantgraph --help``)."""
    from quantgraph.studies.paper import DT_RANGE, MAX_HORIZON

    parser = _Parser(prog="quantgraph", description=__doc__.split("\n\n")[0],
                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    demo = sub.add_parser("demo", help="double integrator, paper config: summary and figure")
    demo.add_argument("--seeds", type=positive_int, default=10, help="number of seeds (default 10)")
    _finish(demo, _cmd_demo, out=(Path("results"), "folder for the summary JSON and the figure (default ./results)"))

    run = sub.add_parser("run", help="run one of the paper's experiments",
                         description="Run one of the paper's experiments over several seeds.")
    run.add_argument("problem", choices=("static-graph", "double-integrator", "cart-pole"),
                     help="which experiment (configurations as in the authors' scripts)")
    run.add_argument("--seeds", type=positive_int, default=10, help="number of seeds (default 10)")
    run.add_argument("--policy", choices=POLICIES, default="shifted",
                     help="threshold policy of the global stage: 'paper' carries tau across windows "
                          "(Alg. 1), 'shifted' (default) starts each window from the previous plan "
                          "shifted by one step, 'cold' starts every window at +inf; ignored for the graph")
    run.add_argument("--prediction-horizon", type=number_in(2, MAX_HORIZON, "a prediction horizon"), default=None,
                     metavar="N_P",
                     help="the paper's N_p, 2 (N_c) … T: each window predicts N_P steps (to min(t+N_P, T)); "
                          "default: to T, as eq. MPC_objective (the double-integrator script's window is N_P=2)")
    run.add_argument("--dt", type=number_in(*DT_RANGE, "a time step in seconds", float), default=None,
                     help=f"time step in seconds, {DT_RANGE[0]:g} … {DT_RANGE[1]:g} (default: 0.1 for the double "
                          "integrator; for the cart pole both 0.05, the script file's, and 0.1, which Fig. 4's "
                          "time axis implies, one run each, reported under 'runs')")
    run.add_argument("--horizon", type=number_in(2, MAX_HORIZON, "a number of steps"), default=None, metavar="T",
                     help=f"number of steps T, 2 (N_c) … {MAX_HORIZON} (default: 12 for the double integrator, 60 "
                          "for the cart pole)")
    run.add_argument("--model", choices=MODELS, default=None,
                     help="cart-pole equations: 'paper' (default; eq. cart_pole as printed, θ̇ in the last term "
                          "of q̈), 'point-mass' (its Lagrangian form, θ̇² there), 'rod' (Barto–Sutton–Anderson)")
    run.add_argument("--local-lookahead", choices=LOOKAHEADS, default=None,
                     help="what the local stage charges on x_{k+1}: 'terminal' (default; the text: P) or "
                          "'next-stage' (the script: Q_{k+1}, P only at the last step)")
    run.add_argument("--no-window-terminal", dest="window_terminal", action="store_false",
                     help="windows charge running costs only (the scripts), not the terminal cost at their "
                          "end (the text, default)")
    run.add_argument("--bits", type=number_in(1, 31, "a number of bits"), default=None, metavar="M",
                     help="the double integrator's global-stage bits per input, 1 … 31 (default 6, the paper's): "
                          "windows of 2·M bits; those whose costs do not fit in memory stream (M = 16: 32 bits)")
    run.add_argument("--engine", choices=("analytic", "counting", "streaming", "statevector"), default=None,
                     help="GroverMin's engine (default analytic; windows that do not fit stream by themselves)")
    run.add_argument("--max-queries", type=number_in(0, what="a query budget", kind=float, above=True), default=None, metavar="Q",
                     help="GroverMin's query budget per search (default: Dürr–Høyer's 22.5·√N + 1.4·lg²N); windows "
                          "whose search ran out of it are counted under 'window_status' and 'failed_windows'")
    run.add_argument("--time-budget", type=time_budget, default=None, metavar="SECONDS",
                     help="refuse, before any work, a run whose closed loops (every seed, window and local stage) "
                          "are expected to take longer (default 3600; 'inf' or 'none': no limit)")
    _finish(run, _cmd_run, out=(None, "folder to write <problem>.json and, for trajectories, <problem>.png"),
            json="print one JSON object instead of a table")

    verify = sub.add_parser("verify", help="gate-level agreement: Aer circuits against the JAX engines",
                            description="Simulate Grover circuits (arithmetic QuadraticFormGate oracle and "
                                        "lookup oracle) on Aer and compare their outcome distributions "
                                        "with the JAX statevector and analytic engines (pass: <= 1e-9).")
    verify.add_argument("--max-qubits", type=positive_int, default=16,
                        help="skip instances with more qubits than this (default 16)")
    _finish(verify, _cmd_verify, json="print one JSON object instead of a table")

    solve = sub.add_parser("solve-qubo", help="search an LP file's QUBO with GroverMin",
                           description="Read an LP file holding an unconstrained binary program (a QUBO, as "
                                       "docplex and qiskit-optimization write them), search it with GroverMin "
                                       "and report the best string, its objective and the oracle queries, and "
                                       f"the exact optimum when it has at most {EXACT_MAX_BITS} variables.")
    solve.add_argument("file", type=Path, help="the LP file")
    solve.add_argument("--seed", type=seed_int, default=0, help="the search's PRNG key, 0 … 2^32 − 1 (default 0)")
    solve.add_argument("--engine", choices=("analytic", "counting", "streaming", "statevector"), default="analytic",
                       help="GroverMin's engine (default analytic; a QUBO whose costs do not fit streams by itself)")
    _finish(solve, _cmd_solve_qubo, json="print one JSON object")

    from quantgraph.studies import STUDIES

    study = sub.add_parser("study", help="run or resume one of the studies (a sweep of cells)",
                           description="Run one study as a sweep over a grid of cells (configuration × seed). "
                                       "Each finished cell is appended to OUT/NAME.jsonl; running again skips "
                                       "finished cells, so an interrupted sweep resumes.")
    study.add_argument("name", choices=tuple(STUDIES), help="which study")
    study.add_argument("--quick", action="store_true", help="a small grid (written to NAME-quick.*)")
    takes = ", ".join(f"{name} (default {s.seeds})" for name, s in STUDIES.items() if s.seeds is not None)
    study.add_argument("--seeds", type=positive_int, default=None, metavar="N",
                       help=f"seeds per configuration, for the studies whose grid takes a number: {takes}; "
                            "seed i is the same in every count, so a larger N resumes a smaller one's cells")
    study.add_argument("--scheduler", default=None, metavar="S",
                       help="run the cells on a Dask cluster: local:N (N worker processes here, as many as fit "
                            "in memory) or tcp://HOST:PORT (a running Dask scheduler, which must answer within 10 s: "
                            "connect, greeting and identity, and have a worker by then); this process alone writes "
                            "the results file")
    _finish(study, _cmd_study, out=(Path("results"), "output folder (default ./results)"),
            json="print the summary as one JSON object")
    return parser


def _finish(parser: argparse.ArgumentParser, run, out: tuple | None = None, json: str | None = None) -> None:
    """A command's last options and its handler ``run``: ``--out`` with ``out = (default, help)``
    and ``--json`` with help ``json``, each where given."""
    if out is not None:
        parser.add_argument("--out", type=output_folder, default=out[0], help=out[1])
    if json is not None:
        parser.add_argument("--json", action="store_true", help=json)
    parser.set_defaults(run=run)


def study_script(name: str, script: str, aliases: dict[str, str] | None = None, argv: list[str] | None = None):
    """The body of a script in experiments/: ``quantgraph study NAME`` on ``argv`` (default
    ``sys.argv[1:]``), writing to ``results/`` beside ``script`` (its ``__file__``) unless
    ``--out`` is given, then ``sys.exit`` with its code; ``aliases`` maps the script's own option
    names onto the command's (``{"--keys": "--seeds"}``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    for old, new in (aliases or {}).items():
        argv = [new + a[len(old):] if a == old or a.startswith(old + "=") else a for a in argv]
    if not any(a == "--out" or a.startswith("--out=") for a in argv):
        argv += ["--out", str(Path(script).resolve().parent / "results")]
    sys.exit(main(["study", name, *argv]))


def main(argv: list[str] | None = None) -> int:
    """Run ``quantgraph`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code (0: success)."""
    from quantgraph._extras import MissingExtra
    from quantgraph.studies.sweeps import SweepBusy

    args = build_parser().parse_args(argv)
    try:
        check_output_folder(getattr(args, "out", None))
        from quantgraph.cache import enable_compilation_cache

        enable_compilation_cache()   # QUANTGRAPH_CACHE_DIR=off turns it off
        return args.run(args)
    except (ValueError, TypeError, SweepBusy, MissingExtra) as err:
        print(f"quantgraph: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"quantgraph: error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
