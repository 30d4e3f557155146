"""A sweep's cases on a Dask cluster: the scheduler's address checked and probed before the
client connects (an unreachable or wrong address is refused within a bounded time), and the cases
submitted with the longest first."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from ...errors import EfgcutError


def check_scheduler_address(address: str) -> tuple[str, str, int]:
    """(protocol, host, port) of tcp://HOST:PORT or tls://HOST:PORT (HOST:PORT means tcp)."""

    def fail(problem):
        raise EfgcutError(
            f"--scheduler {address!r}: {problem}. Fix: give the scheduler's address as "
            "tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786 (what `dask scheduler` prints)"
        )

    protocol, sep, rest = address.strip().partition("://")
    if not sep:
        protocol, rest = "tcp", address.strip()
    if protocol in ("http", "https"):
        fail(f"{protocol}:// is the dashboard's address, not the scheduler's")
    if protocol not in ("tcp", "tls"):
        fail(f"the protocol {protocol}:// is not one efgcut connects with")
    host, colon, port = rest.rpartition(":")
    if not colon or not host or "/" in rest:
        fail("it has no port")
    if not port.isdigit() or not 0 < int(port) < 65536:
        fail(f"the port {port!r} is not a number between 1 and 65535")
    return protocol, host.strip("[]"), int(port)


def _probe(host: str, port: int, timeout_s: float) -> str | None:
    """None if a Dask scheduler answers at host:port within timeout_s, else what went wrong. A
    scheduler sends its handshake first, a frame of a few dozen bytes behind its 8-byte length:
    anything else (silence, an HTTP server, garbage) is refused here, within the time, instead of
    hanging the client or letting it read a garbage length as a huge allocation."""
    import socket
    import struct

    deadline = time.monotonic() + timeout_s
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:

            def read(n):
                data = b""
                while len(data) < n:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        raise TimeoutError
                    sock.settimeout(left)
                    chunk = sock.recv(n - len(data))
                    if not chunk:
                        raise ConnectionError("closed the connection")
                    data += chunk
                return data

            (length,) = struct.unpack("<Q", read(8))
            if not 8 <= length <= 1 << 16:
                return "something listens there but does not speak Dask's protocol"
            read(length)
    except TimeoutError:
        return "something listens there but sends no Dask handshake"
    except (ConnectionError, OSError) as err:
        return f"{type(err).__name__}: {getattr(err, 'strerror', None) or err}"
    return None


def quiet_client_logs() -> None:
    """The Dask client's own log of a lost connection (tracebacks on stderr) silenced: the sweep
    says what happened, once, as a message (for the command line; a script keeps Dask's logs)."""
    import logging

    import distributed  # noqa: F401 - configures its loggers on import: set them after that

    for name in (
        "distributed.client",
        "distributed.comm",
        "distributed.core",
        "distributed.utils",
        "distributed.batched",
    ):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def connect(scheduler: str, timeout_s: float = 5.0):
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - distributed is a dependency
        raise EfgcutError("--scheduler needs the 'distributed' package: pip install distributed") from None
    protocol, host, port = check_scheduler_address(scheduler)
    address = f"{protocol}://{host}:{port}"

    def fail(why):
        raise EfgcutError(
            f"cannot reach the Dask scheduler at {address} within {timeout_s:g} s ({why}). "
            "Fix: check the address and that the scheduler is running"
        ) from None

    if protocol == "tcp":
        problem = _probe(host, port, timeout_s)
        if problem:
            fail(problem)
    # the client's own timeout does not bound every stage of its start: bound it from outside
    box: dict = {}

    def start():
        try:
            box["client"] = Client(address, timeout=f"{timeout_s}s")
        except Exception as err:  # reported below, in the calling thread
            box["error"] = err

    thread = threading.Thread(target=start, daemon=True, name="efgcut-dask-connect")
    thread.start()
    thread.join(timeout_s + 1.0)
    if "client" in box:
        return box["client"]
    fail(type(box["error"]).__name__ if "error" in box else "no answer")


#: How long a sweep waits with no live Dask worker, or without its scheduler, before it stops
#: (resumably, saying so): a worker that restarts or a scheduler that comes back within this time
#: keeps the sweep going. docs/cutting.md states it.
CLUSTER_GONE_S = 30.0
#: How often the sweep looks at its cases and at the cluster (s).
CLUSTER_POLL_S = 1.0


class ClusterGone(Exception):
    """The sweep cannot go on on its cluster: no live worker, or no scheduler, for CLUSTER_GONE_S."""


def run_on_cluster(
    client, work: Callable, tasks: list[tuple[str, tuple]], on_start: Callable[[int, int], None], on_done
) -> None:
    """work(*args) for each (key, args) in tasks on the cluster's workers, in order of priority
    (the first first); on_start(slots, n submitted), then on_done(record) as each comes. Raises
    ClusterGone when the cluster has had no live worker, or the client no scheduler, for
    CLUSTER_GONE_S; an interrupted or stopped sweep cancels every future it submitted (the tasks
    themselves notice it within an increment: `run.run_one`)."""
    slots = max(1, sum(client.nthreads(callback_timeout=CLUSTER_POLL_S * 5).values()))
    futures = []
    try:
        futures = [
            client.submit(work, *args, pure=False, key=f"efgcut-{key}", priority=len(tasks) - rank)
            for rank, (key, args) in enumerate(tasks)
        ]
        on_start(slots, len(futures))
        _collect(client, futures, on_done)
    except BaseException:
        _cancel(client, futures)
        raise


def _collect(client, futures: list, on_done) -> None:
    from concurrent.futures import CancelledError

    from distributed import wait

    pending, seen = set(futures), time.monotonic()
    while pending:
        try:
            done, pending = wait(pending, timeout=CLUSTER_POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        except CancelledError:  # FuturesCancelledError: the client lost its scheduler
            raise ClusterGone(
                f"the connection to the Dask scheduler {client.scheduler.address} was lost (it stopped, "
                "or the network failed)"
            ) from None
        for fut in done:
            on_done(_record(client, fut))
        problem = _cluster_problem(client)
        if problem is None:
            seen = time.monotonic()
        elif time.monotonic() - seen > CLUSTER_GONE_S:
            raise ClusterGone(f"{problem} for {CLUSTER_GONE_S:g} s")


def _cluster_problem(client) -> str | None:
    """None if the client has its scheduler and the scheduler a worker, else what is missing."""
    if client.status not in ("running", "connecting"):
        return f"the connection to the Dask scheduler is {client.status}"
    try:
        threads = client.nthreads(callback_timeout=CLUSTER_POLL_S * 5)
    except Exception:  # the scheduler does not answer: gone, or restarting
        return "the Dask scheduler has not answered"
    return None if threads else "the Dask scheduler has had no worker"


def _record(client, fut) -> dict:
    """The record a finished future holds; a future that the cluster lost (its scheduler gone)
    or whose task could not run there (KilledWorker: its worker died three times) stops the sweep."""
    if fut.status == "finished":
        return fut.result()
    if fut.status == "cancelled":
        raise ClusterGone("the Dask scheduler dropped the sweep's cases (it stopped, or the connection was lost)")
    try:
        fut.result()
    except Exception as err:
        name = type(err).__name__
        if name == "KilledWorker":
            raise ClusterGone(
                f"the worker running {fut.key} died each time it ran the case (killed, or out of memory)"
            ) from None
        raise ClusterGone(f"the case {fut.key} could not run on the cluster ({name}: {err})") from None
    raise ClusterGone(f"the case {fut.key} ended in the state {fut.status!r}")


def _cancel(client, futures: list) -> None:
    """Cancel the sweep's futures within a bounded time (the scheduler may be gone already)."""
    if not futures:
        return
    thread = threading.Thread(target=lambda: _quietly(client.cancel, futures, force=True), daemon=True)
    thread.start()
    thread.join(CLUSTER_POLL_S * 5)


def _quietly(func, *args, **kwargs) -> None:
    try:
        func(*args, **kwargs)
    except Exception:
        pass
