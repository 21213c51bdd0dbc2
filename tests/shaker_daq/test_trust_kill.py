"""A CLI sweep (empty-cup calibration + sweep, one file) killed at any moment of its life:
SIGKILL leaves no file (a rerun just works) or a readable one that `resume` finishes equal
to an uninterrupted run; SIGINT always ends with exit 3 and the file marked ``aborted``.

Each kill is a subprocess running the CLI; they run two at a time. The first moments are
times after the run file appears (within 100 ms of it), the others come after a given point
of the run's 24 (the child prints "point N" after storing each, so the moments span the
whole run however loaded the machine is), plus kills the instant the temporary skeleton
appears.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from shaker_daq.cli import main
from shaker_daq.storage import read_run

ROOT = Path(__file__).resolve().parents[2]
COMMAND = ["sweep", "--scene", "granular", "--seed", "1", "--start", "100", "--stop", "2000",
           "--points", "14", "--calibration-points", "10", "--no-progress"]
N_POINTS = 24
# The CLI, with a probe that prints the number of points stored so far after each one.
CHILD = textwrap.dedent("""
    import sys
    from shaker_daq import engine
    from shaker_daq.cli import main
    store, done = engine.Procedure._store, [0]
    def probe(self, values, runfile):
        store(self, values, runfile)
        done[0] += 1
        print("point", done[0], flush=True)
    engine.Procedure._store = probe
    sys.exit(main(sys.argv[1:]))
""")
ENTRIES = ("calibration", "entry")
# About 140 s of CPU (41 subprocesses of ~1.5 s start-up each, two at a time, the resumes in
# this process meanwhile): ~70 s on 2 idle cores; the timeout leaves room for a loaded one.
pytestmark = pytest.mark.timeout(1800)
#: Kill moments: ("partial",) at the temporary skeleton, ("time", s) after the file appears,
#: ("point", n, s) s after the n-th point is stored.
EARLY = [("time", t) for t in (0.0, 0.005, 0.02, 0.05, 0.09)]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _partials(out):
    return list(out.parent.glob(f".{out.name}.*.partial"))


def _signal_at(out, sig, moment):
    """Run the sweep writing `out` and send `sig` at `moment`; return the exit code."""
    proc = subprocess.Popen([sys.executable, "-c", CHILD, *COMMAND, "--out", str(out)],
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=out.parent)
    try:
        if moment[0] == "point":
            while (line := proc.stdout.readline()) and line.split() != ["point",
                                                                         str(moment[1])]:
                pass
            time.sleep(moment[2])
        else:
            ready = (lambda: _partials(out)) if moment[0] == "partial" else out.exists
            while proc.poll() is None and not ready():
                time.sleep(0.001)
            if moment[0] == "time":
                time.sleep(moment[1])
        proc.send_signal(sig)
        proc.communicate(timeout=120)
        return proc.returncode
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _same_data(a_path, b_path):
    for entry in ENTRIES:
        a, b = read_run(a_path, entry=entry), read_run(b_path, entry=entry)
        assert b.status == "complete", (b_path, entry)
        for key in a.points:
            assert np.array_equal(a.points[key], b.points[key]), (b_path, entry, key)
        assert a.results == b.results, (b_path, entry)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ref.h5"
    assert main([*COMMAND, "--out", str(out)]) == 0
    assert read_run(out).n_points + read_run(out, entry="calibration").n_points == N_POINTS
    return out


def _run_all(tmp_path, sig, moments, then=None):
    """Signal one run per moment, two at a time; `then(out, moment, code)` meanwhile."""
    outs = [tmp_path / f"run{i:02d}" / "s.h5" for i in range(len(moments))]
    for out in outs:
        out.parent.mkdir()
    with ThreadPoolExecutor(2) as pool:
        runs = [pool.submit(_signal_at, out, sig, m) for out, m in zip(outs, moments,
                                                                        strict=True)]
        return [then(out, m, run.result()) for out, m, run in zip(outs, moments, runs,
                                                                   strict=True)]


def test_sigkill_at_20_moments_then_resume_or_rerun_equals_uninterrupted(reference, tmp_path):
    late = [("point", n, d) for n, d in ((1, 0), (2, 0.003), (4, 0.01), (6, 0), (8, 0.003),
                                         (9, 0.01), (10, 0), (10, 0.01), (12, 0.003),
                                         (15, 0), (18, 0.01), (21, 0.003), (23, 0))]
    moments = [("partial",), ("partial",)] + EARLY + late
    assert len(moments) == 20

    def check(out, moment, code):
        kind = _continue(out, moment, code)
        _same_data(reference, out)
        return kind

    kinds = _run_all(tmp_path, signal.SIGKILL, moments, check)
    assert kinds.count("resumed") >= 15 and kinds.count("ended") <= 1, kinds


def _continue(out, moment, code):
    """Resume a killed run, or rerun it if it left no file; say which."""
    if code == 0:  # the run ended before the kill (only possible after its last point)
        assert moment[0] == "point" and moment[1] >= N_POINTS - 1, moment
        return "ended"
    assert code == -signal.SIGKILL
    if not out.exists():  # killed before the skeleton was published: a rerun just works
        assert main([*COMMAND, "--out", str(out)]) == 0, moment
        assert not _partials(out)  # the dead writer's skeleton was cleared
        return "rerun"
    data = read_run(out)  # readable, whichever stage it was in
    assert main(["resume", str(out), "--no-progress"]) == 0, moment
    if data.status == "complete" and data.entry == "entry":  # killed while exiting
        return "ended"
    assert data.status == "running" or data.entry == "calibration", (moment, data)
    return "resumed"


def test_sigint_at_20_moments_always_aborts(tmp_path):
    # up to point 22 of 24: a SIGINT after the last point finds the run complete (exit 0),
    # as it should; on an idle machine the last point and the analysis take < 10 ms
    late = [("point", n, d) for n, d in ((1, 0), (2, 0.01), (3, 0.003), (5, 0), (7, 0.01),
                                         (9, 0.003), (10, 0), (11, 0.01), (13, 0.003),
                                         (15, 0), (17, 0.01), (19, 0.003), (21, 0),
                                         (20, 0.01), (22, 0.003))]
    moments = EARLY + late
    assert len(moments) == 20

    def check(out, moment, code):
        assert code == 3, (moment, code)
        data = read_run(out)
        assert data.status == "aborted", (moment, data.entry, data.status)
        assert data.message == "interrupted by SIGINT"

    _run_all(tmp_path, signal.SIGINT, moments, check)
