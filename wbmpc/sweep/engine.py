"""Ray as the sweep's engine: a local instance or a cluster, tasks retried once when lost.

    with RayPool(workers=2) as pool:                  # a local instance, 2 CPUs
        for index, value in pool.map(function, items, progress=True):
            ...                                       # as they finish

Without ``address`` :class:`RayPool` starts a new local Ray instance in this process
(``ray.init(address="local")``, about 5 s: never one that ``ray start`` left running), on
``workers`` CPUs (default: all of the machine's), that
listens on localhost only (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` before Ray is
imported: the node's address is the loopback one, as Ray does on a laptop) and starts
no dashboard unless ``dashboard`` (``ray[default]`` needed). With ``address``
(``HOST:PORT`` of ``ray start --head``, or ``auto``) it joins that cluster, running at
most ``workers`` tasks at a time when given. A Ray instance already running in this
process is used as it is and left running. Ray's usage statistics are off
(``RAY_USAGE_STATS_ENABLED=0``, for this process, the instance it starts and its
workers) unless the environment says otherwise.

Each item is one Ray task (1 CPU) running ``function(item)``; a task whose worker
process dies (a crash, the OOM killer, a lost node) is retried once (``max_retries=1``);
an exception raised by ``function`` is not retried (``function`` should return its own
failure: :mod:`wbmpc.sweep.worker` does). A task lost twice yields a :class:`Lost`.
``function`` is sent to the workers by value when it comes from outside the package (a
script, a benchmark, a test), so that they need not import its module; wbmpc itself
must be installed where the workers run.
Ray is imported here only, on first use: ``import wbmpc`` and ``wbmpc --help`` never
import it.
"""

from __future__ import annotations

import importlib.util
import ipaddress
import logging
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from wbmpc.core.errors import SweepError

log = logging.getLogger(__name__)

#: Environment of every worker: one thread per BLAS/OpenMP pool (a task is one CPU),
#: no usage statistics.
WORKER_ENV = {
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "RAY_USAGE_STATS_ENABLED": "0",
}


@dataclass(frozen=True)
class Lost:
    """A task whose worker was lost on both tries: what Ray said."""

    message: str


class RayPool:
    """A Ray instance (local or a cluster) to map a function over items on.

    Attributes:
        capacity: tasks run at once (``workers``, else the instance's CPUs).
        address: the instance's GCS address; started: this pool started it.
        start_s: wall time the start or the connection took (s).
    """

    def __init__(self, address: str | None = None, workers: int | None = None,
                 *, dashboard: bool = False):  # fmt: skip
        if workers is not None and workers < 1:
            raise SweepError(f"workers: expected >= 1, got {workers}")
        self._address, self._workers, self._dashboard = address, workers, dashboard
        self.capacity, self.address, self.started, self.start_s = 0, "", False, 0.0
        self._ray: Any = None
        self._task: Any = None

    def __enter__(self) -> RayPool:
        begin = time.perf_counter()
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        if self._address is None:
            os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        if self._dashboard and importlib.util.find_spec("aiohttp") is None:
            raise SweepError("--dashboard needs Ray's dashboard: pip install 'ray[default]'")
        try:
            import ray
        except ImportError as exc:
            raise SweepError(f"sweeps run on Ray: pip install 'wbmpc[sweep]' ({exc})") from exc
        self._ray = ray
        if not ray.is_initialized():
            self._init(ray)
            self.started = True
        context = ray.get_runtime_context()
        self.address = context.gcs_address
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = min(self._workers, cpus) if self._workers else cpus
        self._task = ray.remote(num_cpus=1, max_retries=1, retry_exceptions=False)(_call)
        self.start_s = time.perf_counter() - begin
        where = "the Ray cluster" if self._address is not None else "a local Ray instance"
        where = where if self.started else "the running Ray instance"
        log.info("%s at %s: %d workers (%.1f s)", where, self.address, self.capacity,
                 self.start_s)  # fmt: skip
        return self

    def _init(self, ray: Any) -> None:
        options: dict[str, Any] = {
            "include_dashboard": self._dashboard,
            "dashboard_host": "127.0.0.1",
            "log_to_driver": False,
            "logging_level": logging.WARNING,
            "runtime_env": {"env_vars": WORKER_ENV},
        }
        if self._address is not None:
            try:
                ray.init(address=self._address, **options)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise SweepError(f"cannot join the Ray cluster at {self._address}: {exc}") from exc
            return
        cpus = self._workers or os.cpu_count() or 1
        context = ray.init(address="local", num_cpus=cpus, **options)  # never a running one
        host = context.address_info["node_ip_address"]
        if not ipaddress.ip_address(host).is_loopback:
            ray.shutdown()
            raise SweepError(
                f"the local Ray instance would listen on {host}, not localhost only: Ray was "
                "imported before RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 was set"
            )

    def __exit__(self, *exc: object) -> None:
        if self.started and self._ray is not None:
            self._ray.shutdown()
        self.started = False

    def map(
        self,
        function: Callable[[Any], Any],
        items: Sequence[Any],
        *,
        progress: bool | None = None,
        desc: str = "runs",
    ) -> Iterator[tuple[int, Any]]:
        """``(index, function(items[index]))`` as each task finishes, a :class:`Lost`
        for a task lost twice; at most :attr:`capacity` tasks at once. ``progress``: a
        bar over the items with the time left (None: on a terminal only)."""
        from tqdm import tqdm

        ray = self._ray
        module = sys.modules.get(getattr(function, "__module__", None) or "")
        if module is not None and module.__name__.split(".")[0] != "wbmpc":
            ray.cloudpickle.register_pickle_by_value(module)  # workers need not import it
        function_ref = ray.put(function)
        pending: dict[Any, int] = {}
        queue = list(range(len(items)))[::-1]
        disable = None if progress is None else not progress
        with tqdm(total=len(items), desc=desc, unit="run", disable=disable) as bar:
            while queue or pending:
                while queue and len(pending) < self.capacity:
                    index = queue.pop()
                    pending[self._task.remote(function_ref, items[index])] = index
                ready, _ = ray.wait(list(pending), num_returns=1)
                index = pending.pop(ready[0])
                try:
                    value = ray.get(ready[0])
                except ray.exceptions.RayError as exc:  # the worker died twice
                    value = Lost(f"{type(exc).__name__}: {exc}"[:500])
                bar.update(1)
                yield index, value


def _call(function: Callable[[Any], Any], item: Any) -> Any:
    """The Ray task: ``function(item)`` in a worker."""
    return function(item)
