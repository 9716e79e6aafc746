"""Ctrl-C of a real ``stlcontrol sweep`` on Dask workers: status 130 at once, no traceback,
every finished row kept in runs.parquet."""

import os
import re
import signal
import subprocess
import sys
import threading
import time

import pyarrow.parquet as pq
import pytest

from sweep_cases import TINY, write

_RUNS = re.compile(rb"(\d+)/(\d+) runs")


@pytest.mark.parametrize("target", ["process", "group"])
def test_sigint_to_a_real_sweep_exits_130_and_keeps_the_rows(tmp_path, target):
    # Runs of a few seconds each: the workers are in the middle of one when the signal comes.
    scen = write(tmp_path, TINY.replace("t_final = 3.0", "t_final = 30.0"))
    out = tmp_path / "out"
    env = {**os.environ, "TTY_COMPATIBLE": "1", "TTY_INTERACTIVE": "1", "COLUMNS": "120"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "stlcontrol.cli", "sweep", str(scen), "--samples", "40",
         "--workers", "2", "--no-figures", "--out", str(out)],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        start_new_session=target == "group")
    shown = [b""]

    def read():
        while chunk := proc.stdout.read1(4096):
            shown[0] += chunk

    threading.Thread(target=read, daemon=True).start()

    def finished() -> int:
        found = _RUNS.findall(shown[0])
        return int(found[-1][0]) if found else 0

    t0 = time.monotonic()
    while finished() < 1:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() - t0 < 240, "no run finished"
        time.sleep(0.02)
    before = finished()
    if target == "group":  # a terminal's Ctrl-C: every process of the group gets it
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    t_signal = time.monotonic()
    try:
        rc = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL) if target == "group" else proc.kill()
    elapsed = time.monotonic() - t_signal
    err = proc.stderr.read().decode()
    assert rc == 130, err
    assert elapsed < 3.0, (elapsed, err)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "error:" not in err, err
    assert "interrupted: sweep" in err and "runs.parquet" in err
    rows = pq.read_table(out / "runs.parquet").to_pylist()
    assert before <= len(rows) < 40
    assert len(rows) == finished()  # every run the bar counted as finished is kept
    assert all(r["error"] is None for r in rows)
    assert not list((out / "parts").glob("*.parquet"))  # consolidated
