"""Every bad input is refused before any instrument moves (exit 2, one line naming it);
damaged files exit 4; resume may change the safety limits."""

import json
import os
import signal
import threading
import time

import h5py
import pytest

from shaker_daq import station as station_module
from shaker_daq.cli import main
from shaker_daq.storage import read_run

SMALL = ["--start", "100", "--stop", "1000", "--no-progress"]


@pytest.fixture
def no_instruments(monkeypatch):
    """Fail the test if anything opens the rig."""
    def refuse(*a, **k):
        raise AssertionError("an instrument was opened before the input was checked")

    monkeypatch.setattr(station_module.Station, "virtual", classmethod(refuse))
    monkeypatch.setattr(station_module.Station, "visa", classmethod(refuse))


def _refused(argv, capsys):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize("argv, msg", [
    (["sweep", *SMALL, "--points", "10", "--step", "5"], "--points 10 and --step 5 conflict"),
    (["sweep", *SMALL, "--plan", "log", "--step", "5"], "--step is for --plan lin"),
    (["sweep", *SMALL, "--cup-mass", "0.15", "--calibration-points", "10"],
     "--cup-mass 0.15 and --calibration-points 10 conflict"),
    (["ringdown", "--q-scan", "1004"], "--q-scan 1004 needs --frequency"),
])
def test_conflicting_flags(argv, msg, tmp_path, capsys, no_instruments):
    err = _refused([*argv, "--out", str(tmp_path / "x.h5")], capsys)
    assert msg in err
    assert list(tmp_path.iterdir()) == []


def test_unknown_toml_table(tmp_path, capsys, no_instruments):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[sweeep]\npoints = 10\n")
    err = _refused(["--config", str(cfg), "sweep", "--out", str(tmp_path / "x.h5")], capsys)
    assert f"--config {cfg}: unknown table(s) [sweeep]" in err and "[sweep]" in err


def test_config_that_is_not_utf8_toml(tmp_path, capsys, no_instruments):
    cfg = tmp_path / "binary.toml"
    cfg.write_bytes(b"\xff\xfe\x00\x01points = 3\n")
    err = _refused(["--config", str(cfg), "sweep"], capsys)
    assert err == f"shaker-daq: error: --config {cfg}: not a UTF-8 TOML file (byte 0 is not " \
                  "UTF-8)."


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs Linux's /proc")
def test_unwritable_out_folder_probed_before_the_rig(tmp_path, capsys, no_instruments):
    err = _refused(["sweep", *SMALL, "--cup-mass", "0.15", "--out", "/proc/x.h5"], capsys)
    assert "--out /proc/x.h5: cannot write in /proc" in err
    assert not os.path.exists("/proc/x.h5")


@pytest.mark.parametrize("command", ["analyze", "resume"])
def test_truncated_file_exit_4(command, tmp_path, capsys):
    good = tmp_path / "good.h5"
    assert main(["sweep", *SMALL, "--points", "4", "--cup-mass", "0.15",
                 "--out", str(good)]) == 0
    capsys.readouterr()
    cut = tmp_path / "cut.h5"
    cut.write_bytes(good.read_bytes()[:3000])
    assert main([command, str(cut)]) == 4
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"shaker-daq {command}: cannot read {cut}: damaged or truncated "
                          "HDF5 file (")
    assert "another process" not in err and len(err.splitlines()) == 1


def test_resume_changes_the_safety_limits(tmp_path, capsys):
    out = tmp_path / "il.h5"
    argv = ["sweep", *SMALL, "--points", "4", "--cup-mass", "0.15", "--out", str(out)]
    assert main([*argv, "--max-accel", "5"]) == 3
    assert "safety interlock" in capsys.readouterr().out
    assert main(["resume", str(out), "--max-accel", "-1"]) == 2
    assert "--max-accel must be a positive finite number" in capsys.readouterr().err
    assert main(["resume", str(out), "--max-drive", "0.5"]) == 2  # below the 1 Vpp drive
    assert "max_drive_vpp" in capsys.readouterr().err
    assert main(["resume", str(out), "--max-accel", "200"]) == 0
    data = read_run(out)
    assert data.status == "complete" and data.settings["max_accel"] == 200.0
    with h5py.File(out, "r") as h5:
        log = json.loads(h5["entry/procedure/changes_json"].asstr()[()])
    assert [c["changes"] for c in log] == [{"max_accel": {"old": 5.0, "new": 200.0}}]


def test_sweep_is_one_file_and_resume_names_the_next_stage(tmp_path, capsys):
    out = tmp_path / "s.h5"
    argv = ["sweep", *SMALL, "--points", "4", "--calibration-points", "4", "--out", str(out)]
    assert main([*argv, "--max-accel", "5"]) == 3  # the calibration trips
    text = capsys.readouterr().out
    assert text.startswith("EmptyCupCalibration: aborted — safety interlock")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.h5"]
    assert main(["resume", str(out), "--max-accel", "500"]) == 0
    text = capsys.readouterr().out
    assert "EmptyCupCalibration: complete" in text and "CupSweep: complete" in text
    with h5py.File(out, "r") as h5:
        assert sorted(h5) == ["calibration", "entry"]
        assert [h5[e].attrs["status"] for e in ("calibration", "entry")] == ["complete"] * 2


def test_sigterm_aborts_a_cli_run_cleanly(tmp_path, capsys):
    out = tmp_path / "t.h5"
    before = signal.getsignal(signal.SIGTERM)

    def terminate():
        while not out.exists():
            time.sleep(0.002)
        time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=terminate, daemon=True).start()
    code = main(["sweep", *SMALL, "--points", "40", "--cup-mass", "0.15", "--out", str(out)])
    assert code == 3
    data = read_run(out)
    assert data.status == "aborted" and data.message == "interrupted by SIGTERM"
    assert 0 <= data.n_points < 40
    assert signal.getsignal(signal.SIGTERM) is before  # the handler is the CLI's only in a run
    assert "CupSweep: aborted — interrupted by SIGTERM" in capsys.readouterr().out
