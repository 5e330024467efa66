"""The Dask backend against a LocalCluster: the same table as the process pool."""

from __future__ import annotations

from pathlib import Path

import distributed  # in the test extra: a missing Dask fails, it does not skip
import pytest

from dpctl.cli import main
from dpctl.sweep.engine import run_sweep
from dpctl.sweep.load import load_sweep
from dpctl.sweep.store import tables_equal

SWEEP = """\
sweep:
  name: dask
  base:
    current: {speed_mps: 0.1, direction_deg: 160}
    controller: {knows_current: false, vmax_mps: 0.1}
    initial: {x: -1.0, y: -0.5}
    simulation: {duration_s: 5}
    criteria: {enter_within_s: 5, eps_m: 0.2}
  combine: random
  samples: 40
  seed: 3
  vary:
    current.direction_deg: {distribution: {uniform: [0, 360]}}
    current.speed_mps: {distribution: {choice: [0.05, 0.1, 0.15]}}
    initial.x: {distribution: {uniform: [-1.5, 1.5]}}
"""


def test_dask_and_process_pool_give_identical_tables(tmp_path: Path, capsys) -> None:
    f = tmp_path / "dask.yaml"
    f.write_text(SWEEP)
    pool = run_sweep(load_sweep(f), tmp_path / "pool", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        code = main(["sweep", str(f), "--out", str(tmp_path / "dask"), "--backend", "dask",
                     "--address", cluster.scheduler_address, "--chunk-size", "7", "--quiet"])
        assert code == 0, capsys.readouterr().err
        assert "(dask, " in capsys.readouterr().out
        # and with an existing client, resuming a half-finished folder
        import pyarrow.parquet as pq

        (tmp_path / "dask" / "chunks" / "chunk-000002.parquet").unlink()
        with distributed.Client(cluster) as client:
            res = run_sweep(load_sweep(f), tmp_path / "dask", backend="dask", client=client,
                            resume=True, progress=False)
        assert res.rows_run == 7
    assert tables_equal(pq.read_table(tmp_path / "dask" / "results.parquet"), pool.table)
    assert tables_equal(res.table, pool.table)


def _free_port() -> int:
    """A TCP port nothing listens on (bound, then released)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_failed_connection_writes_nothing_and_the_retry_works(tmp_path: Path, capsys,
                                                              monkeypatch) -> None:
    monkeypatch.setenv("DPCTL_DASK_TIMEOUT", "1s")
    f = tmp_path / "dask.yaml"
    f.write_text(SWEEP)
    out = tmp_path / "o"
    dead = f"tcp://127.0.0.1:{_free_port()}"
    code = main(["sweep", str(f), "--out", str(out), "--backend", "dask", "--address", dead,
                 "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert f"error: --address {dead} is unreachable: cannot reach the Dask scheduler" in err
    assert f"{dead}:1:1" not in err
    assert not out.exists()  # nothing written: the retry below is not refused
    out.mkdir()  # an empty folder the user made stays empty too
    assert main(["sweep", str(f), "--out", str(out), "--backend", "dask", "--address", dead,
                 "--quiet"]) == 2
    assert list(out.iterdir()) == []
    capsys.readouterr()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        code = main(["sweep", str(f), "--out", str(out), "--backend", "dask",
                     "--address", cluster.scheduler_address, "--quiet"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "/40 scenarios passed" in captured.out
    assert (out / "results.parquet").exists()


def test_dask_errors_are_input_errors(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("DPCTL_DASK_TIMEOUT", "1s")
    f = tmp_path / "dask.yaml"
    f.write_text(SWEEP)
    code = main(["sweep", str(f), "--out", str(tmp_path / "o"), "--backend", "dask",
                 "--address", "tcp://127.0.0.1:1", "--quiet"])
    assert code == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err


class _NotDask:
    """A TCP server on 127.0.0.1 that is not a Dask scheduler: it answers every connection
    with `reply` (None: echoes what it gets), then keeps the connection open and silent."""

    def __init__(self, reply: bytes | None):
        import socketserver
        import threading

        class Handler(socketserver.BaseRequestHandler):
            def handle(self) -> None:
                try:
                    if reply is None:
                        while data := self.request.recv(4096):
                            self.request.sendall(data)
                        return
                    self.request.sendall(reply)
                    self.request.recv(1 << 20)  # until the client gives up
                except OSError:
                    pass

        self.server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.address = f"tcp://127.0.0.1:{self.server.server_address[1]}"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.mark.parametrize("reply", [
    b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n",  # Dask read 3.07 EiB from this
    b"\xff" * 64, None, b""], ids=["http", "ff", "echo", "silent"])
def test_address_of_a_server_that_is_not_dask_is_exit_2_quickly(tmp_path: Path, capsys,
                                                                monkeypatch, reply) -> None:
    import time

    monkeypatch.setenv("DPCTL_DASK_TIMEOUT", "2s")
    f = tmp_path / "dask.yaml"
    f.write_text(SWEEP)
    server = _NotDask(reply)
    try:
        t0 = time.monotonic()
        code = main(["sweep", str(f), "--out", str(tmp_path / "o"), "--backend", "dask",
                     "--address", server.address, "--quiet"])
        seconds = time.monotonic() - t0
    finally:
        server.close()
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"--address {server.address} " in err and "Traceback" not in err
    assert ("did not answer as a Dask scheduler" in err
            or "cannot reach the Dask scheduler" in err), err
    assert seconds < 15 and not (tmp_path / "o").exists()


@pytest.mark.parametrize(("content", "says"), [
    (None, "does not exist"), ("{}", "holds no scheduler address"),
    ('{"address": 5}', "holds no scheduler address"), ("[1, 2]", "holds no scheduler address"),
    ("secret-token-123\n", "is not readable JSON"), (b"\x89PNG\x00\xff", "is not readable JSON"),
])
def test_a_bad_scheduler_file_is_exit_2_at_once(tmp_path: Path, capsys, content, says) -> None:
    import time

    f = tmp_path / "dask.yaml"
    f.write_text(SWEEP)
    sched = tmp_path / "scheduler.json"
    if isinstance(content, bytes):
        sched.write_bytes(content)
    elif content is not None:
        sched.write_text(content)
    t0 = time.monotonic()
    code = main(["sweep", str(f), "--out", str(tmp_path / "o"), "--backend", "dask",
                 "--scheduler-file", str(sched), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and f"{sched}: --scheduler-file: {says}" in err, err
    assert "secret-token" not in err and "PNG" not in err and "Traceback" not in err
    assert time.monotonic() - t0 < 10 and not (tmp_path / "o").exists()


def test_a_scheduler_file_of_a_dead_scheduler_is_exit_2(tmp_path: Path, capsys,
                                                        monkeypatch) -> None:
    import json

    monkeypatch.setenv("DPCTL_DASK_TIMEOUT", "1s")
    f = tmp_path / "dask.yaml"
    f.write_text(SWEEP)
    sched = tmp_path / "scheduler.json"
    sched.write_text(json.dumps({"address": f"tcp://127.0.0.1:{_free_port()}"}))
    code = main(["sweep", str(f), "--out", str(tmp_path / "o"), "--backend", "dask",
                 "--scheduler-file", str(sched), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach the Dask scheduler" in err, err
