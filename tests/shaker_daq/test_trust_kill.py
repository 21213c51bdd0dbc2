"""A CLI sweep (empty-cup calibration + sweep, one file) killed at any moment of its life:
SIGKILL leaves no file (a rerun just works) or a readable one that `resume` finishes equal
to an uninterrupted run; SIGINT always ends with exit 3 and the file marked ``aborted``.

Each kill is a subprocess; they run two at a time. Moments are measured from the run file's
appearance, the first ones within 100 ms of it, the rest spread over the run's life (taken
from an uninterrupted run), plus kills the instant the temporary skeleton appears.
"""

import os
import signal
import subprocess
import sys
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
CHILD = "import sys; from shaker_daq.cli import main; sys.exit(main(sys.argv[1:]))"
ENTRIES = ("calibration", "entry")
# About 140 s of CPU (41 subprocesses of ~1.5 s start-up each, two at a time, the resumes in
# this process meanwhile): ~70 s on 2 idle cores; the timeout leaves room for a loaded one.
pytestmark = pytest.mark.timeout(1800)


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _partials(out):
    return list(out.parent.glob(f".{out.name}.*.partial"))


def _signal_at(out, sig, moment):
    """Run the sweep; send `sig` `moment` s after `out` appears (None: at the instant its
    temporary skeleton appears; no signal if `sig` is None). Returns (exit code, seconds
    from the file's appearance to the report of the sweep, or None)."""
    proc = subprocess.Popen([sys.executable, "-c", CHILD, *COMMAND, "--out", str(out)],
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=out.parent)
    try:
        while proc.poll() is None:
            if (out.exists() if moment is not None else _partials(out)):
                break
            time.sleep(0.001)
        t0 = time.perf_counter()
        if sig is None:
            line = ""
            while not line.startswith("CupSweep:"):
                line = proc.stdout.readline()
                assert line, proc.stderr.read()
            life = time.perf_counter() - t0
            proc.communicate(timeout=60)
            return proc.returncode, life
        time.sleep(max(0.0, (moment or 0.0) - (time.perf_counter() - t0)))
        proc.send_signal(sig)
        proc.communicate(timeout=60)
        return proc.returncode, None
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
    code, life = _signal_at(out, None, 0.0)
    assert code == 0 and life > 0
    return out, life


def _moments(life, last):
    early = [0.0, 0.005, 0.02, 0.05, 0.09]  # within 100 ms of the file's appearance
    return early + list(np.linspace(0.12, last * life, 13))


def test_sigkill_at_20_moments_then_resume_or_rerun_equals_uninterrupted(reference, tmp_path):
    ref, life = reference
    moments = [None, None] + _moments(life, 0.95)
    assert len(moments) == 20
    outs = [tmp_path / f"k{i:02d}" / "s.h5" for i in range(len(moments))]
    for out in outs:
        out.parent.mkdir()
    kinds = []
    with ThreadPoolExecutor(2) as pool:  # the next kills run while this process resumes
        runs = [pool.submit(_signal_at, out, signal.SIGKILL, moment)
                for out, moment in zip(outs, moments, strict=True)]
        for out, moment, run in zip(outs, moments, runs, strict=True):
            kinds.append(_continue(out, moment, run.result()[0], life))
            _same_data(ref, out)
    assert kinds.count("resumed") >= 14 and kinds.count("ended") <= 3, kinds


def _continue(out, moment, code, life):
    """Resume a killed run, or rerun it if it left no file; say which."""
    if code == 0:  # the run ended before the kill (only possible at the very end)
        assert moment is not None and moment > 0.5 * life, (moment, life)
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


def test_sigint_at_20_moments_always_aborts(reference, tmp_path):
    _, life = reference
    moments = _moments(life, 0.8)[:-1] + [0.0, 0.03, 0.5 * life]
    assert len(moments) == 20
    outs = [tmp_path / f"i{i:02d}" / "s.h5" for i in range(len(moments))]
    for out in outs:
        out.parent.mkdir()
    with ThreadPoolExecutor(2) as pool:
        codes = list(pool.map(lambda a: _signal_at(a[0], signal.SIGINT, a[1])[0],
                              zip(outs, moments, strict=True)))
    for out, moment, code in zip(outs, moments, codes, strict=True):
        assert code == 3, (moment, code)
        data = read_run(out)
        assert data.status == "aborted", (moment, data.entry, data.status)
        assert data.message == "interrupted by SIGINT"
