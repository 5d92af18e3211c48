"""The Dask executor: the same tables as the local one, byte for byte, on a loopback cluster
the tests start and stop; a worker killed mid-run costs nothing but time."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed", reason="the Dask executor needs distributed: pip install -e '.[dask]'")

from study_helpers import reduced_study  # noqa: E402

from control.experiments import studies  # noqa: E402

# a reduced study: one learner, two seeds, the held-out tables and the comparison on few episodes
GRID = {"algos": ("ppo",), "seeds": (0, 1), "episodes": 96}


def _outputs(folder: Path) -> dict[str, bytes]:
    """Every table and figure of a study (the wall times in timing.json aside)."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and p.name != "timing.json"}


def _study(out: Path, **options) -> dict[str, bytes]:
    with reduced_study():
        studies.study(out, **GRID, **options)
    return _outputs(out)


@pytest.fixture(scope="module")
def local_tables(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "study"
    return _study(out, jobs=2)


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", env={"MUJOCO_GL": "egl"}) as c:
        yield c


def _listening(pids) -> set[str]:
    import psutil

    found = set()
    for pid in pids:
        try:
            for conn in psutil.Process(pid).net_connections(kind="inet"):
                if conn.status == psutil.CONN_LISTEN:
                    found.add(conn.laddr.ip)
        except psutil.NoSuchProcess:
            continue
    return found


def test_dask_gives_the_local_tables_byte_for_byte_on_loopback_only(tmp_path, local_tables, cluster):
    import psutil

    tables = _study(tmp_path / "dask", executor="dask", scheduler=cluster.scheduler_address)
    assert {"key_outcomes.md", "heldout_outcomes.csv", "paired.json", "learning_curves.png"} <= set(tables)
    assert tables == local_tables
    pids = [os.getpid()] + [p.pid for p in psutil.Process().children(recursive=True)]
    assert _listening(pids) <= {"127.0.0.1"}, _listening(pids)


def test_an_ephemeral_cluster_is_started_on_loopback_and_stopped():
    """Without a scheduler: a LocalCluster of ``jobs`` worker processes on 127.0.0.1, gone afterwards."""
    import psutil

    from control.experiments.executors import Task, run_tasks

    before = {p.pid for p in psutil.Process().children(recursive=True)}
    seen: set[str] = set()
    lines: list[str] = []

    def tick():
        pids = [os.getpid()] + [p.pid for p in psutil.Process().children(recursive=True)]
        seen.update(_listening(pids))

    results = run_tasks([Task(f"pid{k}", time.sleep, (1.5,)) for k in range(2)] + [Task("pid", os.getpid, ())],
                        "dask", jobs=2, on_tick=tick, log=lines.append)
    assert results["pid"] != os.getpid()  # ran in a worker process
    assert any("ephemeral LocalCluster on 127.0.0.1, 2 workers" in line for line in lines), lines
    assert seen and seen <= {"127.0.0.1"}, seen
    deadline = time.time() + 10
    while time.time() < deadline and {p.pid for p in psutil.Process().children(recursive=True)} - before:
        time.sleep(0.2)
    assert not {p.pid for p in psutil.Process().children(recursive=True)} - before


def test_a_worker_killed_mid_run_costs_nothing_but_time(tmp_path, local_tables, cluster):
    """SIGKILL the worker process of a run in progress: the run is redone from scratch elsewhere,
    runs finished before the kill are kept as they were, the tables equal an uninterrupted study's."""
    out = tmp_path / "killed"
    killed: dict = {}

    def kill_one_worker():
        deadline = time.time() + 300
        while time.time() < deadline and not killed:
            for progress in (out / studies.ATTEMPTS).glob("*/progress.json"):
                pid = int(progress.parent.name.rsplit("-", 2)[-2])  # <run>.<host>-<pid>-<ns>
                finished = {p.name: (p / "summary.json").stat().st_mtime_ns
                            for p in (out / "runs").glob("*") if (p / "summary.json").exists()}
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    continue
                killed.update(pid=pid, run=progress.parent.name.split(".")[0], finished=finished)
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one_worker, daemon=True)
    killer.start()
    tables = _study(out, executor="dask", scheduler=cluster.scheduler_address)
    killer.join()
    assert killed, "no run was seen in progress to kill its worker"
    assert tables == local_tables
    assert (out / "runs" / killed["run"] / "summary.json").exists()  # the killed run was redone
    for name, stamp in killed["finished"].items():  # and no finished one was
        assert (out / "runs" / name / "summary.json").stat().st_mtime_ns == stamp
    assert not list((out / studies.ATTEMPTS).glob("*/progress.json"))


def test_a_scheduler_address_that_is_not_a_scheduler_fails_in_one_line_before_anything_is_made(tmp_path, capsys):
    import socket

    from control.cli import main

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()  # accepts and never answers, as a dashboard port or another service might
    port = server.getsockname()[1]
    try:
        started = time.time()
        code = main(["study", "--out", str(tmp_path / "s"), "--executor", "dask", "--scheduler",
                     f"tcp://127.0.0.1:{port}"])
    finally:
        server.close()
    err = capsys.readouterr().err
    assert code == 2 and "no Dask scheduler answers there" in err and err.count("\n") == 1, err
    assert time.time() - started < 30 and not (tmp_path / "s").exists()
