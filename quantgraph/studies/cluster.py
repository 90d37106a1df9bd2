"""Sweeps on a Dask distributed cluster: ``--scheduler local:N`` or ``tcp://HOST:PORT``.

``dask_executor(scheduler)`` is a context manager giving a ``concurrent.futures.Executor`` for
``run_sweep``/``run_study``: ``local:N`` starts a ``LocalCluster`` of ``N`` worker processes (one
thread each) on this machine (refused before it starts when ``N`` workers of ``WORKER_BYTES``
each do not fit the memory limit); ``tcp://HOST:PORT`` (or ``tls://``) must be a running Dask
scheduler, which ``check_scheduler`` establishes within ``timeout`` seconds *in all*, TCP
connect, Dask's greeting and an ``identity`` exchange included, before the client connects, and
it must have a worker by the end of that time (one without is refused: no cell would run).
Anything else at that address (a closed port, an HTTP server such as Dask's dashboard, a Dask
worker, a server that accepts and never answers) is refused with one ``ValueError`` line naming
the address, what answered and what to run instead.  The cluster's workers evaluate the batches;
a worker that dies mid-batch loses that batch only, which the scheduler runs again on another
worker (Dask's ``allowed-failures``, 3 by default); the driver alone writes the file.
"""

from __future__ import annotations

import asyncio
import contextlib
import re
import socket
import struct
import threading
import time

from quantgraph._checks import format_bytes, memory_limit_bytes
from quantgraph._extras import require

CONNECT_TIMEOUT = 10.0   # seconds to establish that a scheduler answers (connect, greeting, identity)
GREETING_MAX_BYTES = 1 << 16   # a Dask comm's greeting is one msgpack dict of ~60 bytes
# A worker process of a LocalCluster once it has imported quantgraph and JAX and run a batch
# (its resident size after a static-graph batch, measured: 0.42 GiB; wider windows take more);
# N of them must fit the memory limit.
WORKER_BYTES = 2**29
ADVICE = ("start a scheduler with `dask scheduler` and workers with `dask worker SCHEDULER-ADDRESS`, then "
          "pass the address the scheduler prints (tcp://HOST:8786 by default), or use --scheduler local:N")


def parse_scheduler(scheduler: str) -> tuple[str, int | str]:
    """``("local", N)`` or ``("address", "tcp://HOST:PORT")``; anything else is refused."""
    if not isinstance(scheduler, str):
        raise TypeError(f"scheduler must be a string, got {type(scheduler).__name__}")
    local = re.fullmatch(r"local:(\d+)", scheduler)
    if local:
        workers = int(local.group(1))
        if not 1 <= workers <= 256:
            raise ValueError(f"scheduler local:N takes 1 to 256 workers, got {workers}")
        return "local", workers
    address = re.fullmatch(r"(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+):(\d+)", scheduler)
    if address:
        port = int(address.group(3))
        if not 1 <= port <= 65535:
            raise ValueError(f"scheduler port must be in 1 … 65535, got {port}")
        return "address", scheduler
    raise ValueError(f"scheduler must be local:N (N worker processes here) or tcp://HOST:PORT (a running Dask "
                     f"scheduler; an IPv6 host in brackets), got {scheduler!r}")


def _check_timeout(timeout) -> float:
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not 0 < timeout < float("inf"):
        raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
    return float(timeout)


def check_local_workers(workers: int) -> None:
    """Refuse ``local:N`` when ``N`` worker processes of ``WORKER_BYTES`` do not fit the memory limit."""
    limit = memory_limit_bytes()
    if workers * WORKER_BYTES > limit:
        raise ValueError(f"scheduler local:{workers} starts {workers} worker processes of about "
                         f"{format_bytes(WORKER_BYTES)} each ({format_bytes(workers * WORKER_BYTES)}), more than "
                         f"the limit of {format_bytes(limit)} (half the RAM, or QUANTGRAPH_MAX_BYTES); at most "
                         f"local:{max(limit // WORKER_BYTES, 1)} fits")


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Raise ``ValueError`` (one line) unless a Dask scheduler at ``address`` (``tcp://`` or
    ``tls://HOST:PORT``) answers within ``timeout`` seconds in all: the TCP (and TLS) connect,
    the greeting a Dask server sends first (at most ``GREETING_MAX_BYTES``, read with a raw
    socket, so that no reply of another protocol is taken for a frame length), then an
    ``identity`` request whose answer must come from a ``Scheduler``.  Name lookup included,
    the whole runs in a helper thread that is abandoned (a daemon; its socket times out by
    itself) if it has not finished by then."""
    kind, where = parse_scheduler(address)
    if kind != "address":
        raise ValueError(f"check_scheduler takes tcp://HOST:PORT or tls://HOST:PORT, got {address!r}")
    timeout = _check_timeout(timeout)
    distributed = require("distributed", "cluster", "a sweep on a Dask cluster (--scheduler)")
    # the probe's own deadline comes a little before the wait's, so that its reason is the one given
    deadline = time.monotonic() + timeout - min(0.25, timeout / 10)
    outcome: dict = {}

    def probe():
        try:
            outcome["reason"] = _identify(distributed, where, deadline, timeout)
        except BaseException as err:  # anything at all is a refusal, reported in one line
            outcome["reason"] = (f"the exchange failed ({type(err).__name__}: {err}); it is not a Dask scheduler "
                                 "of a compatible version")

    thread = threading.Thread(target=probe, name="quantgraph-scheduler-probe", daemon=True)
    thread.start()
    thread.join(timeout)
    reason = outcome.get("reason") if not thread.is_alive() else (
        f"it did not answer as a Dask scheduler within {timeout:g} s")
    if reason:
        raise ValueError(f"scheduler {where}: {reason}; {ADVICE}")


def _identify(distributed, address: str, deadline: float, timeout: float) -> str | None:
    """Why ``address`` is not a Dask scheduler answering before ``deadline``, or ``None``."""
    scheme, rest = address.split("://", 1)
    host, port = rest.rsplit(":", 1)
    host = host.strip("[]")
    connection_args = distributed.security.Security().get_connection_args("client")
    context = connection_args.get("ssl_context")
    if scheme == "tls" and context is None:
        return ("tls:// needs Dask's TLS settings (distributed.comm.tls.ca-file, .client.cert and .client.key "
                "in the Dask configuration), and none are set")

    def left() -> float:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise socket.timeout
        return remaining

    silent = (f"it did not send Dask's greeting within {timeout:g} s (a Dask scheduler sends one at once; "
              "an HTTP server, such as Dask's dashboard on port 8787, waits for a request): it is not a Dask "
              "scheduler, or it did not answer in time")
    try:
        sock = socket.create_connection((host, int(port)), timeout=left())
    except ConnectionRefusedError:
        return "nothing listens there (connection refused)"
    except socket.timeout:
        return f"the TCP connection was not accepted within {timeout:g} s"
    except OSError as err:
        return f"it cannot be reached ({err.strerror or err})"
    try:
        if scheme == "tls":
            sock.settimeout(left())
            sock = context.wrap_socket(sock, server_hostname=host if context.check_hostname else None)
        head = _read_exactly(sock, 8, left)
        if len(head) < 8:
            return (f"it closed the connection after {len(head)} bytes, without Dask's greeting: it is not a "
                    "Dask scheduler")
        (size,) = struct.unpack("<Q", head)
        if not 16 <= size <= GREETING_MAX_BYTES:
            what = " (an HTTP server, such as Dask's dashboard?)" if head.startswith(b"HTTP") else ""
            return (f"it answered {head!r}{what}, which is not Dask's protocol (a greeting of {size} bytes): "
                    "it is not a Dask scheduler")
        body = _read_exactly(sock, size, left)
        try:
            greeting = distributed.protocol.core.loads(distributed.protocol.utils.unpack_frames(body))
        except Exception:
            greeting = None
        if len(body) < size or not (isinstance(greeting, dict) and "python" in greeting):
            return f"its first message {(head + body)[:24]!r}… is not Dask's greeting: it is not a Dask scheduler"
    except socket.timeout:
        return silent
    except OSError as err:
        return f"the connection failed ({type(err).__name__}: {err}): it is not a Dask scheduler"
    finally:
        sock.close()

    async def ask():
        comm = await distributed.comm.connect(address, timeout=left(), **connection_args)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(ask(), left()))
    except (socket.timeout, asyncio.TimeoutError, TimeoutError):
        return f"it sent Dask's greeting but did not answer an identity request within {timeout:g} s"
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind == "Scheduler":
        return None
    if kind in ("Worker", "Nanny"):
        boss = reply.get("scheduler")
        return (f"it is a Dask {kind.lower()}, not the scheduler"
                + (f" (its scheduler is {boss}: pass that address)" if isinstance(boss, str) else ""))
    return f"it speaks Dask's protocol but is not a scheduler (its identity: {str(reply)[:80]})"


def _read_exactly(sock: socket.socket, n: int, left) -> bytes:
    """Up to ``n`` bytes from ``sock`` (fewer only if the peer closes), each ``recv`` within ``left()`` s."""
    data = b""
    while len(data) < n:
        sock.settimeout(left())
        chunk = sock.recv(n - len(data))
        if not chunk:
            break
        data += chunk
    return data


@contextlib.contextmanager
def dask_executor(scheduler: str, timeout: float = CONNECT_TIMEOUT):
    """A Dask client's executor for ``scheduler`` (see the module docstring), closed on exit.
    An address is checked first (``check_scheduler``, within ``timeout`` s); the client then
    connects, and the scheduler must have a worker, within what is left of it."""
    kind, where = parse_scheduler(scheduler)
    timeout = _check_timeout(timeout)
    distributed = require("distributed", "cluster", "a sweep on a Dask cluster (--scheduler)")
    cluster = None
    if kind == "local":
        check_local_workers(where)
        cluster = distributed.LocalCluster(n_workers=where, threads_per_worker=1, processes=True,
                                           dashboard_address=None)
        client = distributed.Client(cluster, timeout=timeout)
    else:
        start = time.monotonic()
        check_scheduler(where, timeout)
        try:
            client = distributed.Client(where, timeout=max(timeout - (time.monotonic() - start), 0.1))
        except Exception as err:   # a scheduler that answered the check and then failed the client
            raise ValueError(f"scheduler {where}: the client could not connect within {timeout:g} s "
                             f"({type(err).__name__}: {err}); {ADVICE}") from None
        try:   # without a worker, every batch would wait for one forever
            client.wait_for_workers(1, timeout=max(timeout - (time.monotonic() - start), 0.1))
        except Exception:
            client.close()
            raise ValueError(f"scheduler {where}: it has no workers (none connected within {timeout:g} s), so "
                             f"no cell would ever run; start some with `dask worker {where}`, or use "
                             "--scheduler local:N") from None
    try:
        yield client.get_executor()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
