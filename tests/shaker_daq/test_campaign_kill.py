"""kill -9 of `shaker-daq campaign` at the moments a file can be in — just created (no
calibration), calibrated (no epoch), part-way (two epochs of three) — then `shaker-daq
resume`: every time the file equals an uninterrupted run's, in every number it holds.

The file is rewritten atomically after the calibration and after each epoch (temporary file
and rename), so a kill between two writes leaves the last one: these states are all a kill
can leave. The uninterrupted run is made once per module.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shaker_daq.campaign import read_campaign

ROOT = Path(__file__).resolve().parents[2]
SCHEDULE = ('schedule = [[0, "desiccant"], [6, "K2CO3"]]\nepochs = [3, 20, 30]\n'
            '[cup]\nkind = "lin"\nstart_hz = 500.0\nstop_hz = 7500.0\npoints = 24\n'
            '[bar]\nkind = "adaptive"\nstart_hz = 2000.0\nstop_hz = 4500.0\n'
            'coarse_points = 31\n')
CLI = [sys.executable, "-c", "import sys; from shaker_daq.cli import main; "
       "sys.exit(main(sys.argv[1:]))"]
#: What the file holds when the kill comes: (calibration present, epochs on disk). One epoch
#: of three is test_campaign.py's test_resume_after_kill_equals_an_uninterrupted_run.
MOMENTS = {"created": (False, 0), "calibrated": (True, 0), "two epochs": (True, 2)}


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")


@pytest.fixture(scope="module")
def schedule(tmp_path_factory):
    d = tmp_path_factory.mktemp("kill")
    path = d / "short.toml"
    path.write_text(SCHEDULE, encoding="utf-8")
    whole = d / "whole.h5"
    subprocess.run([*CLI, "campaign", "--schedule", str(path), "--out", str(whole),
                    "--no-progress"], env=_env(), cwd=d, check=True, capture_output=True)
    return path, read_campaign(whole)


def _state(path):
    """(calibration present, epochs on disk) of the file, or None while it is unreadable."""
    try:
        data = read_campaign(path)
    except (OSError, KeyError, ValueError):
        return None
    return data["calibration"] is not None, len(data["epochs"])


@pytest.mark.timeout(600)
@pytest.mark.parametrize("moment", list(MOMENTS))
def test_kill_at_any_state_then_resume_equals_uninterrupted(schedule, tmp_path, moment):
    sched, whole = schedule
    cut = tmp_path / "cut.h5"
    proc = subprocess.Popen([*CLI, "campaign", "--schedule", str(sched), "--out", str(cut),
                             "--no-progress"], env=_env(), cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:   # kill -9 the moment it is there
        if cut.exists() and _state(cut) == MOMENTS[moment]:
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    left = read_campaign(cut)
    assert left["status"] == "running"
    assert (left["calibration"] is not None, len(left["epochs"])) == MOMENTS[moment]
    assert subprocess.run([*CLI, "resume", str(cut), "--no-progress"], env=_env(),
                          cwd=tmp_path, capture_output=True).returncode == 0
    done = read_campaign(cut)
    assert done["status"] == "complete"
    assert done["calibration"] == whole["calibration"]
    assert json.dumps(done["summary"]) == json.dumps(whole["summary"])
    for a, b in zip(whole["epochs"], done["epochs"], strict=True):
        for part in ("cup", "bar"):
            assert a[part].keys() == b[part].keys()
            for k in a[part]:
                assert np.array_equal(a[part][k], b[part][k]), (part, k)
        assert {k: v for k, v in a.items() if k not in ("cup", "bar")} == \
            {k: v for k, v in b.items() if k not in ("cup", "bar")}
    for k in ("hour", "humidity", "temperature_c"):
        assert np.array_equal(whole["humidity_log"][k], done["humidity_log"][k]), k
