"""Executors: the same sweep gives the same results whatever runs it and on how many workers."""

from __future__ import annotations

import pytest
from test_sweep_support import comparable, shortest_path_chunk, write_arena

from hexplan.components import Budget, Executor
from hexplan.errors import HexplanError, UnknownComponent
from hexplan.sweep import SweepSpec, Variant, make_executor, read_results, run_sweep


def small_spec(tmp_path) -> SweepSpec:
    return SweepSpec(str(write_arena(tmp_path)), ("sp", "other"), (Budget(1), Budget(9), Budget(400)), 10, seed=11,
                     variants=(Variant(""), Variant("slow", (("predator.speed", "0.2"),))))


def test_local_and_dask_with_different_worker_counts_give_identical_results(tmp_path):
    spec = small_spec(tmp_path)
    results = {}
    runs = [("local", {"workers": 0}, None), ("local", {"workers": 1}, 7), ("dask", {"workers": 2}, 3)]
    for name, options, chunk in runs:
        executor = make_executor(name, options)
        assert isinstance(executor, Executor)
        out = tmp_path / f"{name}-{options['workers']}.jsonl"
        try:
            run_sweep(spec, executor, out, fn=shortest_path_chunk, chunk_size=chunk)
        finally:
            executor.close()
        episodes = read_results(out)[2]
        assert len(episodes) == 2 * 3 * 2 * 10
        results[(name, options["workers"])] = episodes
    dask_pids = {r["pid"] for r in results[("dask", 2)]}
    assert len(dask_pids) >= 1 and all(pid not in dask_pids for pid in {r["pid"] for r in results[("local", 1)]})
    reference = comparable(results[("local", 0)])
    assert {r["outcome"] for r in reference} >= {"goal", "capture"}  # the outcomes really vary with the seed
    for key, episodes in results.items():
        assert comparable(episodes) == reference, key


def test_local_pool_yields_chunks_as_they_finish(tmp_path):
    executor = make_executor("local", {"workers": 2})
    try:
        chunks = [[i] for i in range(7)]
        got = sorted(x for part in executor.map(_square_all, chunks) for x in part)
    finally:
        executor.close()
    assert got == [i * i for i in range(7)]


def _square_all(xs):
    return [x * x for x in xs]


def test_executor_names_and_parameters_are_checked():
    with pytest.raises(UnknownComponent, match="did you mean 'dask'"):
        make_executor("dusk")
    with pytest.raises(HexplanError, match="workers"):
        make_executor("local", {"workers": -1})
    with pytest.raises(HexplanError, match="wrokers.*did you mean 'workers'"):
        make_executor("local", {}, {"wrokers": 2})


def test_dask_reports_an_unreachable_scheduler():
    with pytest.raises(HexplanError, match="cannot reach the scheduler"):
        make_executor("dask", {"scheduler": "tcp://127.0.0.1:9"}, {"connect_timeout": "1s"})


def test_dask_dashboard_addresses_default_to_loopback():
    from hexplan_plugins.executors.dask import dashboard_address

    assert dashboard_address(None) == "127.0.0.1:0"
    assert dashboard_address(":8787") == "127.0.0.1:8787"
    assert dashboard_address("8787") == "127.0.0.1:8787"
    assert dashboard_address("0.0.0.0:8787") == "0.0.0.0:8787"  # an explicit host is the user's choice


def test_the_local_dask_cluster_serves_its_dashboard_on_loopback_only():
    executor = make_executor("dask", {"workers": 1})
    try:
        server = executor._cluster.scheduler.http_server
        bound = [s.getsockname()[0] for s in server._sockets.values()]
    finally:
        executor.close()
    assert bound and all(host in ("127.0.0.1", "::1") for host in bound), bound


def _sleep_then_echo(xs):
    import time

    time.sleep(30)
    return xs


def test_closing_an_interrupted_local_pool_leaves_no_pipe_for_the_exit_hook():
    # concurrent.futures' exit hook writes to the pool's wake-up pipe without a lock (Python 3.11); a
    # close racing that write printed "OSError: [Errno 9] Bad file descriptor" after a Ctrl-C. The pool
    # is closed only once its manager thread has closed the pipe, so the hook finds it marked closed.
    from hexplan_plugins.executors.local import LocalExecutor

    executor = LocalExecutor(workers=1, start_method="fork")
    pool = executor._get_pool()
    executor._running.add(pool.submit(_sleep_then_echo, [3]))  # a chunk still running: the pool is abandoned
    manager, wakeup = pool._executor_manager_thread, pool._executor_manager_thread_wakeup
    assert manager is not None and manager.is_alive()
    executor.close()
    assert not manager.is_alive() and wakeup._closed


def _sleep_3s_then_echo(chunk):
    import time

    time.sleep(3)
    return chunk


def test_a_ctrl_c_while_dask_works_is_raised_from_hexplans_loop_not_inside_dask():
    # raised inside distributed's sync(), a KeyboardInterrupt can make its event-loop thread print a
    # traceback (tests/test_ctrl_c.py saw one); the executor notes the signal and raises it itself
    import os
    import signal
    import threading
    import traceback

    executor = make_executor("dask", {"workers": 1})
    try:
        chunks = executor.map(_sleep_3s_then_echo, [[1], [2]])
        threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT)).start()
        with pytest.raises(KeyboardInterrupt) as raised:
            next(chunks)
        innermost = traceback.extract_tb(raised.value.__traceback__)[-1]
        assert innermost.name == "check" and innermost.filename.endswith("dask.py")
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    finally:
        executor.close()
