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


def run_on_cluster(
    client, work: Callable, tasks: list[tuple[str, tuple]], on_start: Callable[[int, int], None], on_done
) -> None:
    """work(*args) for each (key, args) in tasks on the cluster's workers, in order of priority
    (the first first); on_start(slots, n submitted), then on_done(record) as each comes."""
    from distributed import as_completed as dask_completed

    slots = max(1, sum(client.nthreads().values()))
    futures = []
    try:
        futures = [
            client.submit(work, *args, pure=False, key=f"efgcut-{key}", priority=len(tasks) - rank)
            for rank, (key, args) in enumerate(tasks)
        ]
        on_start(slots, len(futures))
        for fut in dask_completed(futures):
            on_done(fut.result())
    except BaseException:
        client.cancel(futures)
        raise
