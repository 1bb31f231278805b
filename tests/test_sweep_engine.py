"""The Ray engine on toy tasks: order, a lost worker retried once, twice lost reported."""

from __future__ import annotations

import ipaddress
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from wbmpc.core.errors import SweepError
from wbmpc.sweep.engine import Lost, RayPool


@dataclass(frozen=True)
class DiesOnce:
    """Kills its worker process the first time it sees an item (a crash mid-run)."""

    marks: str

    def __call__(self, item: int) -> tuple[int, int]:
        mark = Path(self.marks) / f"{item}.started"
        if item % 2 and not mark.exists():
            mark.write_text("")
            os._exit(3)  # the worker process is gone, as after a segfault
        return item * item, os.getpid()


@dataclass(frozen=True)
class AlwaysDies:
    def __call__(self, item: int) -> int:
        os._exit(4)


def _loopback(ip: str) -> bool:
    address = ipaddress.ip_address(ip)
    return (getattr(address, "ipv4_mapped", None) or address).is_loopback  # ::ffff:127.0.0.1


@pytest.fixture(scope="module")
def pool():
    with RayPool(workers=1) as pool:
        yield pool


@pytest.mark.slow
def test_a_local_instance_listens_on_localhost_without_usage_stats(pool):
    import ray

    host = pool.address.rsplit(":", 1)[0]
    assert ipaddress.ip_address(host).is_loopback and pool.started and pool.capacity == 1
    assert os.environ["RAY_USAGE_STATS_ENABLED"] == "0"
    assert ray.get(ray.remote(lambda: os.environ.get("RAY_USAGE_STATS_ENABLED")).remote()) == "0"


@pytest.mark.slow
def test_every_socket_of_the_local_instance_is_on_localhost(pool):
    import psutil

    ray_processes = psutil.Process().children(recursive=True)
    assert any("raylet" in p.name() for p in ray_processes)
    listening = [
        (p.name(), c.laddr)
        for p in ray_processes
        for c in p.net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN
    ]
    outside = [(name, a) for name, a in listening if not _loopback(a.ip)]
    assert listening and outside == []


@pytest.mark.slow
def test_a_worker_lost_mid_task_is_retried_once(pool, tmp_path):
    results = dict(pool.map(DiesOnce(str(tmp_path)), [0, 1, 2, 3], progress=False))
    assert sorted(results) == [0, 1, 2, 3]
    assert [results[i][0] for i in range(4)] == [0, 1, 4, 9]  # the odd ones on their retry
    assert sorted(p.name for p in tmp_path.iterdir()) == ["1.started", "3.started"]


@pytest.mark.slow
def test_a_worker_lost_twice_is_reported_and_the_rest_goes_on(pool, tmp_path):
    results = dict(pool.map(AlwaysDies(), [0], progress=False))
    assert isinstance(results[0], Lost) and results[0].message
    ((index, (square, _)),) = pool.map(DiesOnce(str(tmp_path)), [2], progress=False)
    assert (index, square) == (0, 4)  # the pool still works


@pytest.mark.slow
def test_ray_is_not_imported_by_the_package_or_the_help():
    code = (
        "import sys, wbmpc, wbmpc.sweep.sweep, wbmpc.cli.main as m; "
        "m.build_parser().format_help(); print('ray' in sys.modules)"
    )
    import subprocess

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_workers_must_be_positive():
    with pytest.raises(SweepError):
        RayPool(workers=0)
