"""The sweep layer: threads and a Dask LocalCluster on loopback give the same bits, in task order;
a worker killed mid-sweep changes nothing; Ctrl-C and --resume recompute nothing finished; bad
schedulers are refused in one line."""

from __future__ import annotations

import dataclasses
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
import pytest

from stickslip_mj import cli
from stickslip_mj.core import resume, sweep
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.schema import Array, Exact, Text
from stickslip_mj.maps.calibration import calibrate
from stickslip_mj.maps.errormap import measure_errormap
from stickslip_mj.maps.measure import Measured, Timing, measure
from stickslip_mj.maps.tasks import join, measure_tasks, run_measure_task, swept_measure
from stickslip_mj.physics.drive import Axis, AxisCommand

distributed = pytest.importorskip("distributed", reason="the optional package distributed "
                                  "(pip install 'stickslip_mj[cluster]') is not installed")
cloudpickle = pytest.importorskip("cloudpickle")
# The toy task functions below travel to the workers by value (the workers cannot import tests/).
cloudpickle.register_pickle_by_value(sys.modules[__name__])

# 20 ms runs: short, and the calibration still rises with frequency on its three points.
SHORT = Timing(soft_start=0.005, settle=0.005, window=0.01)


def _same(a: Measured, b: Measured) -> None:
    for f in dataclasses.fields(Measured):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                  silence_logs=50) as cluster, \
            distributed.Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def dask(client):
    return sweep.DaskSweeper(client, "a test cluster")


@pytest.fixture(scope="module")
def short_map(as_built):
    """A 3-point calibration with 20 ms runs (plain measure), and its error-map reference."""
    inv = calibrate(as_built, grid=3, timing=SHORT, nthread=2)
    ref = measure_errormap(as_built, inv, "xy", 3, axis_points=2, nthread=2)
    return inv, ref


def test_threads_and_local_cluster_give_the_plain_bits(as_built, short_map, dask):
    inv, ref = short_map
    for sweeper in (sweep.ThreadSweeper(2), dask):
        res = measure_errormap(as_built, inv, "xy", 3, axis_points=2,
                               measurer=swept_measure(sweeper, runs_per_task=2))
        np.testing.assert_array_equal(res.performed, ref.performed)
        np.testing.assert_array_equal(res.axis_performed, ref.axis_performed)
        np.testing.assert_array_equal(res.axis_spread, ref.axis_spread)
        np.testing.assert_array_equal(res.u_max, ref.u_max)
        np.testing.assert_array_equal(res.c, ref.c)
    cal = calibrate(as_built, grid=3, timing=SHORT, measurer=swept_measure(dask)).calibration
    for name in ("velocity", "repeat", "scan_velocity"):
        np.testing.assert_array_equal(getattr(cal, name), getattr(inv.calibration, name))


def slow_echo(spec: int, *, nthread: int, progress) -> np.ndarray:
    """Later tasks finish first: the last sleeps least."""
    time.sleep(0.05 * (6 - spec))
    return np.random.default_rng(spec).normal(size=3)


def test_results_come_back_in_task_order(dask):
    for sweeper in (sweep.ThreadSweeper(3), dask):
        seen = []
        out = sweeper.run(slow_echo, range(6), progress=seen.append)
        for i, v in enumerate(out):
            np.testing.assert_array_equal(v, np.random.default_rng(i).normal(size=3))
        assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)


def test_a_worker_killed_mid_sweep_changes_nothing(as_built, client, dask):
    drives = [{Axis.X: AxisCommand.stepping(f, 150.0, 1)} for f in np.linspace(200, 900, 8)]
    ref = measure(as_built, drives, timing=SHORT, nthread=2)
    killed = []

    def kill_one(share: float) -> None:
        if killed or share == 0.0 or share == 1.0:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy, "some worker must hold one of the tasks left"
        pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    res = swept_measure(dask, runs_per_task=1)
    tasks = measure_tasks(as_built, drives, SHORT, 1)
    parts = dask.run(run_measure_task, tasks, progress=kill_one)
    assert killed, "the sweep ended before a worker could be killed"
    _same(join(parts), ref)
    client.wait_for_workers(2, timeout=60)  # the nanny has started a new worker
    assert killed[0] not in client.run(os.getpid).values()
    _same(res(as_built, drives, timing=SHORT), ref)


@dataclass(frozen=True)
class Toy:
    value: np.ndarray
    flags: np.ndarray
    label: str
    pair: tuple
    count: int

    @classmethod
    def stored(cls, spec: int) -> resume.Stored:
        return resume.Stored(
            fields=(Text("label"), Exact("pair", [spec, "a"]), Exact("count", spec * 7)),
            arrays=(Array("value", (4,), dtype="float64"), Array("flags", (2,), dtype="bool")),
            tuples=("pair",))


CALLS: dict[int, int] = {}


def counted(spec: int, *, nthread: int, progress) -> Toy:
    CALLS[spec] = CALLS.get(spec, 0) + 1
    rng = np.random.default_rng(spec)
    return Toy(rng.normal(size=4), rng.normal(size=2) > 0, f"task {spec}", (spec, "a"),
               spec * 7)


def _interrupt_after(k: int, n: int):
    def progress(share: float) -> None:
        if share >= k / n:
            raise KeyboardInterrupt

    return progress


def test_ctrl_c_then_resume_recomputes_nothing_finished(tmp_path):
    CALLS.clear()
    fresh = sweep.ThreadSweeper(1).run(counted, range(7))
    CALLS.clear()
    folder = tmp_path / "resume"
    threads = sweep.ThreadSweeper(1)
    with pytest.raises(KeyboardInterrupt):
        threads.run(counted, range(7), progress=_interrupt_after(3, 7), resume=folder,
                    result_type=Toy, settings=dict(n=7))
    stored = sorted(int(p.stem.split("-")[1]) for p in folder.glob("task-*.npz"))
    assert len(stored) >= 3 and len(stored) < 7
    before = dict(CALLS)
    out = threads.run(counted, range(7), resume=folder, result_type=Toy, settings=dict(n=7))
    for i in stored:
        assert CALLS[i] == before[i] == 1, f"task {i} was finished and is computed again"
    assert all(CALLS[i] >= 1 for i in range(7))
    for a, b in zip(out, fresh, strict=True):
        np.testing.assert_array_equal(a.value, b.value)
        np.testing.assert_array_equal(a.flags, b.flags)
        assert a.flags.dtype == bool and (a.label, a.pair, a.count) == (b.label, b.pair, b.count)
    CALLS.clear()
    again = threads.run(counted, range(7), resume=folder, result_type=Toy, settings=dict(n=7))
    assert CALLS == {} and [a.count for a in again] == [b.count for b in fresh]


TICKS: dict[int, int] = {}


def ticking(spec: int, *, nthread: int, progress) -> int:
    """A 3 s task that reports its progress every 10 ms (as a rollout does every chunk)."""
    for k in range(300):
        time.sleep(0.01)
        TICKS[spec] = k
        progress(k / 300)
    return spec


def test_ctrl_c_stops_the_running_tasks_at_their_next_report():
    def interrupt(share: float) -> None:
        if share > 0:
            raise KeyboardInterrupt

    TICKS.clear()
    with pytest.raises(KeyboardInterrupt):
        sweep.ThreadSweeper(2).run(ticking, range(4), progress=interrupt)
    # The two running tasks stopped early, the others never started, and no thread is left
    # running a task (one left in MuJoCo's C code when the interpreter exits crashes it).
    assert sorted(TICKS) == [0, 1] and max(TICKS.values()) < 100
    assert not [t for t in threading.enumerate() if t.name.startswith("sweep-")]


def test_resume_on_the_cluster_keeps_the_bits(as_built, dask, tmp_path):
    drives = [{Axis.Y: AxisCommand.stepping(f, 150.0, -1)} for f in (300.0, 700.0, 1100.0)]
    ref = measure(as_built, drives, timing=SHORT, nthread=2)
    folder = tmp_path / "r"
    _same(swept_measure(dask, resume=folder, runs_per_task=1)(as_built, drives, timing=SHORT),
          ref)
    (folder / "task-00001.npz").unlink()  # as if Ctrl-C came before task 1 finished
    _same(swept_measure(sweep.ThreadSweeper(2), resume=folder, runs_per_task=1)(
        as_built, drives, timing=SHORT), ref)


def test_a_folder_of_other_settings_is_refused(tmp_path):
    folder = tmp_path / "resume"
    sweep.ThreadSweeper(1).run(counted, range(3), resume=folder, result_type=Toy,
                               settings=dict(grid=3))
    with pytest.raises(UserError, match=r"other settings \(grid 3 there, 5 here\)"):
        sweep.ThreadSweeper(1).run(counted, range(5), resume=folder, result_type=Toy,
                                   settings=dict(grid=5))
    with pytest.raises(UserError, match="other settings"):
        sweep.ThreadSweeper(1).run(slow_echo, range(3), resume=folder, result_type=Toy)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(UserError, match="folder of other files"):
        sweep.ThreadSweeper(1).run(counted, range(3), resume=other, result_type=Toy)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_bad_address_is_one_line_and_exit_2(tmp_path):
    # The connect timeout is what keeps the refusal within 10 s (the rest is start-up).
    assert sweep.CONNECT_TIMEOUT <= 5
    address = f"tcp://127.0.0.1:{_closed_port()}"
    proc = subprocess.run([sys.executable, "-m", "stickslip_mj.cli", "calibrate", "--scheduler",
                           address, "--grid", "2", "--out", str(tmp_path / "m.npz")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "no Dask scheduler answered" in proc.stderr
    assert address in proc.stderr and not (tmp_path / "m.npz").exists()


@pytest.mark.parametrize(("argv", "says"), [
    (["--scheduler", "somewhere"], "--scheduler 'somewhere' is not accepted"),
    (["--workers", "2"], "--workers 2 is for --scheduler local"),
    (["--scheduler", "local", "--workers", "0"], "--workers 0 is not accepted"),
])
def test_bad_sweep_options_are_refused(argv, says, tmp_path, capsys):
    assert cli.main(["calibrate", "--grid", "2", "--out", str(tmp_path / "m.npz"), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err


def test_local_without_distributed_says_so(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` fails
    assert cli.main(["calibrate", "--grid", "2", "--scheduler", "local",
                     "--out", str(tmp_path / "m.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "distributed" in err and sweep.CLUSTER_INSTALL in err
    with sweep.open_sweeper("threads") as sw:  # threads need no distributed
        assert sw.run(slow_echo, [5])[0].shape == (3,)
