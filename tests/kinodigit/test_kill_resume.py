"""``kinodigit run`` killed with SIGKILL at random moments resumes, and ends with the results of an unbroken run.

Every output is written atomically, so whatever a killed run leaves in
``out/`` is either absent or complete: here, byte for byte the unbroken
run's file. The tracking results saved per camera and round
(``out/.tracking/``) let each restart go on from where the last one was.
No process of a killed run outlives it (its tracking workers end with it).
"""

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

OUTPUTS = ("tracks2d.csv", "points3d.csv", "kinematics.csv")


def _command(folder):
    return [sys.executable, "-m", "kinodigit.cli", "-q", "run", str(folder)]


def _summary(folder):
    s = json.loads((folder / "out" / "summary.json").read_text())
    s.pop("timings_s")  # wall times differ from run to run
    return s


def test_killed_runs_resume_to_the_unbroken_result(small_trial, tmp_path):
    ref = tmp_path / "ref"
    shutil.copytree(small_trial, ref)
    t0 = time.perf_counter()
    subprocess.run(_command(ref), check=True, capture_output=True, timeout=600)
    wall = time.perf_counter() - t0
    expected = {n: (ref / "out" / n).read_bytes() for n in OUTPUTS}
    rng = np.random.default_rng(20261214)
    kills = 0
    for round_no in range(3):  # three trials from scratch, each killed at up to two random moments
        trial = tmp_path / f"round{round_no}"
        shutil.copytree(small_trial, trial)
        for attempt in range(3):
            delay = float(rng.uniform(0.15, 0.95) * wall) if attempt < 2 else None  # the last one may finish
            log = tmp_path / f"round{round_no}-{attempt}.log"
            with open(log, "wb") as err:
                p = subprocess.Popen(_command(trial), stdout=subprocess.DEVNULL, stderr=err)
            try:
                p.wait(timeout=delay)
            except subprocess.TimeoutExpired:
                family = _descendants(p.pid)
                p.send_signal(signal.SIGKILL)
                p.wait()
                kills += 1
                assert not _survivors(family), "a worker of the killed run is still alive"
                _check_left(trial / "out", expected)
                continue
            assert p.returncode == 0, log.read_text()[-2000:]
            break
        for n in OUTPUTS:
            assert (trial / "out" / n).read_bytes() == expected[n], (round_no, n)
        assert _summary(trial) == _summary(ref)
    assert kills >= 3  # several kills, at different moments


def _check_left(out, expected):
    """What a killed run left is complete: no temporary file, each output the unbroken run's bytes."""
    if not out.exists():
        return
    assert not list(out.rglob("*.tmp"))
    for n in OUTPUTS:
        if (out / n).exists():
            assert (out / n).read_bytes() == expected[n], n


def _descendants(pid: int) -> set[int]:
    """The pids of every living descendant of ``pid`` (from ``/proc``)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), ()):
            out.add(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has ended; only its exit status is left


def _survivors(pids, wait_s: float = 5.0) -> set[int]:
    """Those of ``pids`` still alive after up to ``wait_s`` (a worker's watchdog polls every 0.5 s)."""
    end = time.monotonic() + wait_s
    alive = {q for q in pids if _alive(q)}
    while alive and time.monotonic() < end:
        time.sleep(0.1)
        alive = {q for q in alive if _alive(q)}
    return alive


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux's /proc to find the workers")
def test_the_workers_of_a_killed_run_end_with_it(small_trial):
    p = subprocess.Popen(_command(small_trial) + ["--workers", "2", "--no-resume"], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    try:
        family: set[int] = set()
        end = time.monotonic() + 120
        while len(family) < 2 and p.poll() is None and time.monotonic() < end:  # both cameras' workers running
            time.sleep(0.05)
            family = _descendants(p.pid)
        assert len(family) >= 2, "the run never started its two tracking workers"
        p.send_signal(signal.SIGKILL)
        p.wait()
        assert not _survivors(family), "a worker of the killed run is still alive"
    finally:
        if p.poll() is None:
            p.kill()
