"""Hostile input to the command and the sweep framework (issue 27): every case is refused at
once, with exit code 2 and one line that names the option, the value and what is allowed, and
nothing is written or allocated first.  The command runs in this process (``cli.main``), so
that a traceback would fail the test and the refusals' times are measured without a start-up."""

import contextlib
import json
import os
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from quantgraph import cli
from quantgraph.studies import cluster, load, paper, run_study
from quantgraph.studies.sweeps import read_results, run_sweep


def _refused(capsys, *argv, within=30.0):
    """``quantgraph ARGV`` exits 2 within ``within`` s with one line on stderr; returns the line."""
    start = time.perf_counter()
    try:
        code = cli.main(list(argv))
    except SystemExit as exit_:   # argparse's refusals
        code = exit_.code
    seconds = time.perf_counter() - start
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in err, err
    assert seconds < within, f"refused after {seconds:.1f} s"
    return lines[0]


def _toy(config, seeds):
    return [{"value": config["a"] * 100 + s} for s in seeds]


# ------------------------------------------------------------------ --scheduler (tracebacks and hangs 1)
class _Answering(BaseHTTPRequestHandler):
    def do_GET(self):
        self.send_response(200)
        self.end_headers()
        self.wfile.write(b"<html>a dashboard</html>")

    def log_message(self, *args):
        pass


@contextlib.contextmanager
def _raw_server(greeting: bytes | None):
    """A loopback server that sends ``greeting`` on accept (``None``: never a byte) and holds
    every connection open until the test ends; it stops itself within 0.2 s after."""
    listener = socket.create_server(("127.0.0.1", 0))
    listener.settimeout(0.2)
    stop, held = threading.Event(), []

    def serve():
        while not stop.is_set():
            try:
                conn, _ = listener.accept()
            except socket.timeout:
                continue
            held.append(conn)
            if greeting is not None:
                conn.sendall(greeting)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(5)
        for conn in held:
            conn.close()
        listener.close()


@contextlib.contextmanager
def _http_server():
    """``http.server`` on a free loopback port, answering GET requests; shut down after."""
    server = ThreadingHTTPServer(("127.0.0.1", 0), _Answering)
    server.daemon_threads, server.block_on_close = True, False
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)


def _closed_port():
    with socket.create_server(("127.0.0.1", 0)) as s:
        port = s.getsockname()[1]
    return contextlib.nullcontext(f"tcp://127.0.0.1:{port}")   # closed again: nothing listens there


@pytest.mark.parametrize("server, reason", [
    (_http_server, "did not send Dask's greeting within 2 s"),               # answers requests, speaks second
    (lambda: _raw_server(b"HTTP/1.1 400 Bad Request\r\n\r\n"), "answered b'HTTP/1.1' (an HTTP server"),  # 3.07 EiB
    (lambda: _raw_server(None), "did not send Dask's greeting within 2 s"),   # accepts, never answers
    (lambda: _raw_server(b"\x10\x00\x00\x00\x00\x00\x00\x00" + b"\x00" * 16), "is not Dask's greeting"),
    (_closed_port, "nothing listens there (connection refused)"),
])
def test_a_scheduler_address_that_is_no_dask_scheduler_is_refused_within_the_timeout(
        capsys, tmp_path, monkeypatch, server, reason):
    pytest.importorskip("distributed")
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 2.0)
    with server() as address:
        line = _refused(capsys, "study", "static-graph", "--quick", "--seeds", "1", "--scheduler", address,
                        "--out", str(tmp_path), within=4.0)
    assert f"scheduler {address}: " in line and reason in line and "dask scheduler" in line, line
    assert "--scheduler local:N" in line
    assert not (tmp_path / "static-graph-quick.jsonl").exists()   # refused before the sweep


def test_a_scheduler_without_workers_is_refused_not_waited_on_forever(capsys, tmp_path, monkeypatch):
    """A real Dask scheduler (in this process, over TCP) with no worker: no batch would ever run."""
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 1.5)
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1",
                                  scheduler_port=0, dashboard_address=None) as local:
        address = local.scheduler_address
        line = _refused(capsys, "study", "static-graph", "--quick", "--seeds", "1", "--scheduler", address,
                        "--out", str(tmp_path), within=4.0)
    assert f"scheduler {address}: it has no workers (none connected within 1.5 s)" in line, line
    assert f"dask worker {address}" in line and "--scheduler local:N" in line, line
    assert not (tmp_path / "static-graph-quick.jsonl").exists()   # refused before the sweep


def test_the_probe_itself_is_bounded_and_refuses_tls_without_settings():
    pytest.importorskip("distributed")
    with _raw_server(None) as address:
        start = time.perf_counter()
        with pytest.raises(ValueError, match="within 0.5 s"):
            cluster.check_scheduler(address, timeout=0.5)
        assert time.perf_counter() - start < 1.0
    with pytest.raises(ValueError, match="tls:// needs Dask's TLS settings"):
        cluster.check_scheduler("tls://127.0.0.1:9", timeout=1)


def test_local_workers_that_do_not_fit_memory_are_refused_before_a_cluster_starts(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", str(2 * cluster.WORKER_BYTES))
    start = time.perf_counter()
    with pytest.raises(ValueError, match="local:3 starts 3 worker processes .* at most local:2 fits"):
        with cluster.dask_executor("local:3"):
            pass
    assert time.perf_counter() - start < 2


# ------------------------------------------------------------------ counts from the user (tracebacks and hangs 4)
@pytest.mark.parametrize("argv", [
    ("run", "double-integrator", "--seeds", "2000000000"),
    ("run", "static-graph", "--seeds", "2000000000"),
    ("run", "cart-pole", "--seeds", "2000000000", "--horizon", "8"),
    ("demo", "--seeds", "2000000000"),
    ("run", "double-integrator", "--seeds", str(10**30)),
])
def test_a_count_of_seeds_that_does_not_fit_memory_is_refused_at_once(capsys, tmp_path, argv):
    line = _refused(capsys, *argv, "--out", str(tmp_path / "out"), within=20.0)
    seeds = int(argv[argv.index("--seeds") + 1])
    assert f"seeds={seeds} needs about" in line and "at most" in line and "seeds fit" in line, line
    assert not any((tmp_path / "out").iterdir())                       # nothing written


def test_an_empty_batch_of_keys_is_refused_saying_it_is_empty():
    """``split(K, 0)`` (typed or legacy) or no seeds: the message says the batch is empty, before any compile."""
    import jax

    from quantgraph.solver.batch import solve_batch
    from quantgraph.studies.common import seed_keys

    problem, config = paper.double_integrator_setup()
    for keys in (jax.random.split(jax.random.key(0), 0), jax.random.split(jax.random.PRNGKey(0), 0)):
        with pytest.raises(ValueError, match=r"keys is an empty batch \(shape \(0,.*pass at least one key"):
            solve_batch(problem, keys, config)
    with pytest.raises(ValueError, match="the list of seeds is empty"):
        seed_keys([])


def test_the_seed_estimate_is_the_arithmetic_and_its_maximum_fits(monkeypatch):
    problem, config = paper.double_integrator_setup()
    per_seed = paper.KEY_BYTES + paper.SEED_RECORD_BYTES + 2 * paper.solution_bytes(problem, config)
    # by hand: T = 12, n_x = 2, n_u = 1, 11 windows of N_c = 2: 8·(2·13·2 + 2·12·3 + 11·12) bytes a solution
    assert paper.solution_bytes(problem, config) == 8 * (52 + 72 + 132)
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", str(100 * per_seed))
    assert paper.check_seeds(100, problem, config) == 100               # exactly at the limit: allowed
    with pytest.raises(ValueError, match="seeds=101 needs about .* at most 100 seeds fit"):
        paper.check_seeds(101, problem, config)
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "1000")
    with pytest.raises(ValueError, match="seed index 99 needs a split of 100 keys"):
        paper.paper_keys([3, 99])
    with pytest.raises(ValueError, match="seed indices >= 0"):
        paper.paper_keys([-1])


def test_a_study_s_seeds_and_a_sweep_s_cells_are_counted_before_the_grid_is_built(capsys, tmp_path, monkeypatch):
    line = _refused(capsys, "study", "static-graph", "--quick", "--seeds", "2000000000", "--out", str(tmp_path))
    assert "2000000000 cells (1 configurations × 2000000000 seeds) need about" in line
    assert "seeds a configuration fit" in line
    with pytest.raises(ValueError, match="cells .* need about"):
        run_study("static-graph", tmp_path, quick=True, seeds=10**15)
    with pytest.raises(TypeError, match="seeds must be an integer"):
        run_study("static-graph", tmp_path, quick=True, seeds=2.5)
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "100000")
    grid = [{"a": 1, "seed": s} for s in range(100)]                    # 100 · 1024 bytes > 100 000
    with pytest.raises(ValueError, match="100 cells need about 102400 bytes .* at most 97 cells fit"):
        run_sweep("toy", grid, _toy, tmp_path)
    assert not (tmp_path / "toy.jsonl").exists()
    assert len(run_sweep("toy", grid[:97], _toy, tmp_path)) == 97


# ------------------------------------------------------------------ option ranges (unclear errors: --dt 1e200)
@pytest.mark.parametrize("argv, option", [
    (("run", "double-integrator", "--dt", "1e200"), "--dt"),
    (("run", "cart-pole", "--dt", "1e200"), "--dt"),
    (("run", "double-integrator", "--dt", "0"), "--dt"),
    (("run", "double-integrator", "--dt", "inf"), "--dt"),
    (("run", "double-integrator", "--dt", "1e-7"), "--dt"),
    (("run", "double-integrator", "--dt", "11"), "--dt"),
    (("run", "double-integrator", "--horizon", "1"), "--horizon"),
    (("run", "double-integrator", "--horizon", "1000000000"), "--horizon"),
    (("run", "cart-pole", "--horizon", "10001"), "--horizon"),
    (("run", "double-integrator", "--prediction-horizon", "1"), "--prediction-horizon"),
    (("run", "double-integrator", "--prediction-horizon", "13"), "--prediction-horizon 13 is past the horizon T=12"),
    (("run", "cart-pole", "--prediction-horizon", "61"), "--prediction-horizon 61 is past the horizon T=60"),
    (("run", "cart-pole", "--horizon", "8", "--prediction-horizon", "9"), "past the horizon T=8"),
    (("run", "double-integrator", "--bits", "32"), "--bits"),
    (("run", "double-integrator", "--bits", "1000000000"), "--bits"),
])
def test_numeric_options_are_refused_outside_their_range_naming_the_option(capsys, argv, option):
    line = _refused(capsys, *argv, within=20.0)
    assert option in line, line
    if "--dt" in argv:
        assert "1e-06 … 10" in line


@pytest.mark.parametrize("argv, message", [
    (("run", "double-integrator", "--max-queries", "0"), "--max-queries: expected a query budget > 0 and finite, got 0"),
    (("run", "double-integrator", "--max-queries", "inf"), "> 0 and finite, got inf"),
    (("run", "double-integrator", "--max-queries", "nan"), "> 0 and finite, got nan"),
    (("run", "double-integrator", "--max-queries", "lots"), "> 0 and finite, got 'lots'"),
    (("run", "double-integrator", "--dt", "nan"), "--dt: expected a time step in seconds in 1e-06 … 10, got nan"),
    (("run", "double-integrator", "--horizon", "2.5"), "--horizon: expected a number of steps in 2 … 10000, got '2.5'"),
    (("run", "double-integrator", "--bits", "0"), "--bits: expected a number of bits in 1 … 31, got 0"),
    (("run", "double-integrator", "--seeds", "0"), "--seeds: expected an integer ≥ 1, got 0"),
    (("verify", "--max-qubits", "x"), "--max-qubits: expected an integer ≥ 1, got 'x'"),
    (("solve-qubo", "f.lp", "--seed", "4294967296"), "--seed: expected an integer seed in 0 … 4294967295, got 4294967296"),
    (("run", "double-integrator", "--time-budget", "0"), "--time-budget: expected a time budget in seconds > 0"),
    (("run", "double-integrator", "--time-budget", "soon"), "got 'soon'"),
])
def test_every_numeric_option_says_its_kind_range_and_the_value(capsys, argv, message):
    """One argparse type (``cli.number_in``) for every numeric option: the message names the kind, the
    range (bounds open or closed as allowed) and the text given."""
    assert message in _refused(capsys, *argv)


def test_the_library_names_dt_and_the_horizons_too():
    for setup in (paper.double_integrator_setup, paper.cart_pole_setup):
        with pytest.raises(ValueError, match=r"dt must be a finite number >= 1e-06 and <= 10, got 1e\+200"):
            setup(dt=1e200)
        with pytest.raises(ValueError, match="horizon must be >= 1 and <= 10000, got 1000000000"):
            setup(horizon=10**9)
        with pytest.raises(ValueError, match=r"horizon must be at least the control horizon N_c=2 \(.*\), got 1"):
            setup(horizon=1)
        with pytest.raises(ValueError, match=r"prediction_horizon \(N_p\) must be at most the horizon T=8 .*got 9"):
            setup(horizon=8, prediction_horizon=9)
    with pytest.raises(ValueError, match="dt must be"):
        paper.run_double_integrator(1, dt=float("nan"))


# ------------------------------------------------------------------ paths: --out '', files that are folders
@pytest.mark.parametrize("argv", [
    ("run", "double-integrator", "--out", ""),
    ("run", "static-graph", "--out", "   "),
    ("demo", "--out", ""),
    ("study", "static-graph", "--quick", "--out", ""),
])
def test_an_empty_out_is_refused_and_nothing_lands_in_the_current_folder(capsys, tmp_path, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    line = _refused(capsys, *argv)
    assert "--out" in line and "empty path would mean the current folder" in line
    assert list(tmp_path.iterdir()) == []


def test_empty_paths_are_refused_by_the_library(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for call in (lambda: run_sweep("toy", [{"a": 1, "seed": 0}], _toy, ""),
                 lambda: run_study("static-graph", "", quick=True),
                 lambda: load("")):
        with pytest.raises(ValueError, match="empty path would mean the current folder"):
            call()
    with pytest.raises(ValueError, match="NUL byte"):
        run_sweep("toy", [{"a": 1, "seed": 0}], _toy, "a\0b")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, target", [
    (("study", "static-graph", "--quick", "--seeds", "1"), "static-graph-quick.jsonl"),
    (("study", "static-graph", "--quick", "--seeds", "1"), "static-graph-quick.json"),
    (("study", "static-graph", "--quick", "--seeds", "1"), "static-graph-quick.md"),
    (("study", "static-graph", "--quick", "--seeds", "1"), "static-graph-quick.png"),
    (("run", "double-integrator", "--seeds", "1"), "double-integrator.png"),
    (("run", "static-graph", "--seeds", "1"), "static-graph.json"),
    (("run", "cart-pole", "--seeds", "1", "--horizon", "4"), "cart-pole-dt0.1.png"),
    (("demo", "--seeds", "1"), "double-integrator.json"),
])
def test_an_output_file_that_is_a_folder_is_refused_before_any_work(capsys, tmp_path, argv, target):
    (tmp_path / target).mkdir()
    line = _refused(capsys, *argv, "--out", str(tmp_path), within=20.0)
    assert f"{tmp_path / target} is a folder, not a file" in line and "Errno" not in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == [target]        # nothing else written


def test_a_results_file_that_is_a_fifo_is_refused_not_waited_on(tmp_path):
    os.mkfifo(tmp_path / "toy.jsonl")
    with pytest.raises(ValueError, match="toy.jsonl is not a regular file"):
        run_sweep("toy", [{"a": 1, "seed": 0}], _toy, tmp_path)
    from quantgraph._io import write_text_atomic

    (tmp_path / "summary.json").mkdir()
    with pytest.raises(ValueError, match="summary.json is a folder, not a file"):
        write_text_atomic(tmp_path / "summary.json", "{}")


def test_a_results_file_this_user_cannot_append_to_is_refused_with_one_line(tmp_path, monkeypatch):
    path = tmp_path / "toy.jsonl"
    path.write_text("")
    path.chmod(0o444)
    if os.access(path, os.W_OK):   # root writes anything: stand in for the permission bits
        real = os.access
        monkeypatch.setattr(os, "access", lambda p, mode: False if str(p) == str(path) else real(p, mode))
    with pytest.raises(ValueError, match="toy.jsonl cannot be read and appended to by this user"):
        run_sweep("toy", [{"a": 1, "seed": 0}], _toy, tmp_path)


# ------------------------------------------------------------------ a results file records which sweep wrote it
def test_a_results_file_of_another_sweep_is_refused_on_resume_and_load(tmp_path):
    grid = [{"a": a, "seed": s} for a in (1, 2) for s in range(2)]
    run_sweep("first", grid, _toy, tmp_path)
    lines = [json.loads(line) for line in (tmp_path / "first.jsonl").read_text().splitlines()]
    assert [r["sweep"] for r in lines] == ["first"] * 4                 # every line names its sweep
    (tmp_path / "second.jsonl").write_text((tmp_path / "first.jsonl").read_text())
    calls = []
    with pytest.raises(ValueError, match="second.jsonl, line 1: it was written by sweep 'first', not by this "
                                         "one, 'second'"):
        run_sweep("second", grid, lambda c, s: calls.append(s) or _toy(c, s), tmp_path)
    assert calls == [] and (tmp_path / "second.jsonl").read_text() == (tmp_path / "first.jsonl").read_text()
    # a study's file under another study's (or configuration's) name: both names in the refusal
    record = {"sweep": "static-graph-quick", "cell": {"seed": 0}, "result": {}}
    for name in ("static-graph", "fidelity-quick"):
        (tmp_path / f"{name}.jsonl").write_text(json.dumps(record) + "\n")
        with pytest.raises(ValueError, match=f"{name}.jsonl is named for sweep '{name}', but sweep "
                                             "'static-graph-quick' wrote it"):
            load(tmp_path / f"{name}.jsonl")
    with pytest.raises(ValueError, match="written by sweep 'static-graph-quick', not by this one, 'static-graph'"):
        run_study("static-graph", tmp_path, seeds=1)
    # under a name that is no study's it loads, checked against the study it records
    (tmp_path / "backup.jsonl").write_text(json.dumps(record) + "\n")
    with pytest.raises(ValueError, match="backup.jsonl, line 1: its result has no field 'path'"):
        load(tmp_path / "backup.jsonl")


def test_files_from_before_the_sweep_was_recorded_are_read_with_a_warning(tmp_path):
    path = tmp_path / "toy.jsonl"
    path.write_text(json.dumps({"cell": {"a": 1, "seed": 0}, "result": {"value": 100}}) + "\n")
    with pytest.warns(UserWarning, match="1 of its lines record no sweep name"):
        rows = run_sweep("toy", [{"a": 1, "seed": s} for s in range(2)], _toy, tmp_path)
    assert [r["value"] for _, r in rows] == [100, 101]
    assert [json.loads(line).get("sweep") for line in path.read_text().splitlines()] == [None, "toy"]
    with pytest.warns(UserWarning, match="1 of its lines"):
        assert len(read_results(path, name="toy")) == 2


# ------------------------------------------------------------------ a folder's load: the 'study' column
def test_a_folder_load_refuses_a_file_with_its_own_study_column(tmp_path):
    pytest.importorskip("pandas")
    run_sweep("plain", [{"a": 1, "seed": 0}], _toy, tmp_path)
    run_sweep("own", [{"a": 1, "seed": 0}], lambda c, s: [{"study": "mine", "value": 1}], tmp_path)
    with pytest.raises(ValueError, match="own.jsonl has a column 'study' of its own"):
        load(tmp_path)
    alone = load(tmp_path / "own.jsonl")
    assert alone["study"].tolist() == ["mine"] and "cell_study" not in alone.columns
    (tmp_path / "own.jsonl").unlink()
    assert load(tmp_path)["study"].tolist() == ["plain"]


def test_a_result_entry_whose_prefixed_name_is_taken_is_refused(tmp_path):
    pytest.importorskip("pandas")
    run_sweep("clash", [{"a": 1, "seed": 0}], lambda c, s: [{"seed": 5, "result_seed": 7}], tmp_path)
    with pytest.raises(ValueError, match="result entry 'seed' would be column 'result_seed', which another result"):
        load(tmp_path / "clash.jsonl")
    run_sweep("fine", [{"a": 1, "seed": 0}], lambda c, s: [{"seed": 5}], tmp_path)
    row = load(tmp_path / "fine.jsonl").iloc[0]
    assert (row["seed"], row["result_seed"]) == (0, 5)


# ------------------------------------------------------------------ the hostile review after the fixes
def test_results_lines_are_strict_json_and_end_at_newlines_only(tmp_path):
    """``NaN``/``Infinity`` are not JSON (the writer never emits them): a line holding one is refused, not
    resumed as a NaN cost; a U+2028 or U+0085 inside a JSON string is text, not a line break."""
    grid = [{"a": 1, "seed": 0}, {"a": 2, "seed": 0}]
    run_sweep("toy", grid, lambda config, seeds: [{"value": 1.5, "label": "x\u2028y\x85z"} for _ in seeds],
              tmp_path, progress=False)
    path = tmp_path / "toy.jsonl"
    assert len(read_results(path)) == 2     # the odd characters stay inside their strings
    path.write_text(path.read_text(encoding="utf-8").replace("1.5", "NaN", 1), encoding="utf-8")
    with pytest.raises(ValueError, match=r"line 1: it is not JSON \(NaN is not JSON"):
        read_results(path)


def test_a_run_expected_past_its_time_budget_is_refused_before_any_work(capsys, tmp_path):
    """``--time-budget`` reaches ``QuantGraphConfig.time_budget`` (the closed loops' estimate, checked
    before anything is compiled); ``inf`` lifts it; the static graph has no closed loop to budget."""
    line = _refused(capsys, "run", "double-integrator", "--horizon", "400", "--seeds", "2", "--time-budget", "0.01",
                    "--out", str(tmp_path))
    assert "T=400" in line and "time_budget=0.01 s" in line
    assert not list(tmp_path.iterdir())
    assert "applies to the closed loops" in _refused(capsys, "run", "static-graph", "--time-budget", "5")
    assert cli.time_budget("inf") == cli.time_budget(" None ") == float("inf")
    problem, config = paper.double_integrator_setup(time_budget=None)
    assert config.time_budget is None
