"""Tiles rendered on a Dask cluster: a concurrent.futures executor on it (``--dask``) and a
wrapper whose futures fail, instead of blocking forever, when no tile comes back in time."""

from __future__ import annotations

import contextlib
import threading
import time
from concurrent.futures import Executor, Future

from blender_scripts.cli import ScriptError, one_line

#: Seconds --dask waits for the next tile before giving up (a worker that died or hangs).
DASK_TIMEOUT = 120.0


class DaskStalled(Exception):
    """No tile came back from the Dask workers within the timeout."""


class BoundedExecutor(Executor):
    """An executor wrapping another one so that waiting on its futures ends: when no task has
    finished for ``timeout`` seconds, every pending future fails with DaskStalled (a dead or
    hanging worker would otherwise keep ``concurrent.futures.wait`` blocked forever)."""

    def __init__(self, inner, timeout: float):
        self.inner = inner
        self.timeout = float(timeout)
        self.pending: set = set()
        self.lock = threading.RLock()  # cancelling inner may call _finish at once
        self.last = time.monotonic()
        self.closed = threading.Event()
        self.watchdog = threading.Thread(target=self._watch, daemon=True)
        self.watchdog.start()

    def submit(self, fn, /, *args, **kwargs):
        inner = self.inner.submit(fn, *args, **kwargs)
        outer = _LinkedFuture(inner)
        with self.lock:
            self.pending.add(outer)
            self.last = time.monotonic() if len(self.pending) == 1 else self.last
        inner.add_done_callback(lambda done: self._finish(outer, done))
        return outer

    def _finish(self, outer, inner) -> None:
        with self.lock:
            self.pending.discard(outer)
            self.last = time.monotonic()
            if outer.done():
                return
            if inner.cancelled():
                outer.cancel()
            elif inner.exception() is not None:
                outer.set_exception(inner.exception())
            else:
                outer.set_result(inner.result())

    def _watch(self) -> None:
        while not self.closed.wait(min(1.0, self.timeout / 4)):
            with self.lock:
                if not self.pending or time.monotonic() - self.last < self.timeout:
                    continue
                stalled, self.pending = self.pending, set()
            error = DaskStalled(
                f"no tile came back from the Dask workers in {self.timeout:g} s "
                "(a worker died or cannot load the scene; see the worker logs)"
            )
            for outer in stalled:
                with contextlib.suppress(Exception):
                    outer.set_exception(error)
                    outer.inner.cancel()

    def close(self) -> None:
        self.closed.set()

    def shutdown(self, wait=True, *, cancel_futures=False):
        self.close()


class _LinkedFuture(Future):
    """A future settled from ``inner``; cancelling it cancels ``inner``."""

    def __init__(self, inner):
        super().__init__()
        self.inner = inner

    def cancel(self) -> bool:
        self.inner.cancel()
        return super().cancel()


@contextlib.contextmanager
def dask_executor(address: str, workers: int | None):
    """A concurrent.futures executor on a Dask cluster: ``local:N`` starts a LocalCluster of N
    processes here, anything else is a scheduler address (``tcp://host:8786``)."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ScriptError("--dask needs dask: pip install 'dask[distributed]'") from None
    cluster = None
    if address.startswith("local:"):
        try:
            n = int(address.split(":", 1)[1])
        except ValueError:
            raise ScriptError(f"--dask local:N needs a number; got {address!r}") from None
        if n < 1:
            raise ScriptError(f"--dask local:N needs at least 1 worker; got {address!r}")
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, dashboard_address=None)
        except Exception as error:
            raise ScriptError(f"cannot start a local Dask cluster: {one_line(error)}") from None
        client = Client(cluster)
    else:
        try:
            client = Client(address, timeout=10)
        except OSError as error:
            raise ScriptError(f"cannot reach the Dask scheduler {address}: {error}") from None
    try:
        yield client.get_executor()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
