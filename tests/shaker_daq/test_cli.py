"""The ``shaker-daq`` command line: exit codes, TOML config, analyze, errors that say what to fix."""

import json
import math

import pytest

from shaker_daq.cli import main, parse


def test_no_command_prints_help(capsys):
    assert main([]) == 0
    assert "demo" in capsys.readouterr().out


@pytest.mark.parametrize("argv, msg", [
    (["sweep", "--start", "5000", "--stop", "100"], "must be less than `stop_hz`"),
    (["sweep", "--start", "-5", "--stop", "100"], "positive frequency"),
    (["sweep", "--start", "nan", "--stop", "100"], "NaN"),
    (["sweep", "--points", "0", "--cup-mass", "0.15"], "`points` must be at least 2"),
    (["bar-scan", "--plan", "lin", "--start", "100", "--stop", "4e7"],
     "outside the generator's range"),
    (["sweep", "--amplitude", "9", "--max-drive", "5", "--cup-mass", "0.1"], "max_drive_vpp"),
    (["sweep", "--generator", "TCPIP0::x::INSTR"], "give both --generator and --scope"),
    (["sweep", "--station", "no-such.toml"], "does not exist"),
])
def test_bad_input_exit_2_before_anything_is_written(argv, msg, tmp_path, capsys):
    out = tmp_path / "never.h5"
    assert main([*argv, "--out", str(out)]) == 2
    assert msg in capsys.readouterr().err
    assert not out.exists()


def test_sweep_then_analyze_json(tmp_path, capsys):
    out = tmp_path / "s.h5"
    assert main(["sweep", "--start", "100", "--stop", "2000", "--points", "20",
                 "--cup-mass", "0.15035", "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["analyze", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "complete" and summary["points"] == 20
    em = summary["effective_mass"]
    assert em["f_min_hz"] == 100.0 and em["f_max_hz"] == 2000.0
    assert em["units"] == "kg"


def test_bar_scan_and_analyze_resonances(tmp_path, capsys):
    out = tmp_path / "b.h5"
    assert main(["bar-scan", "--scene", "empty", "--plan", "lin", "--start", "3000",
                 "--stop", "3030", "--points", "61", "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["analyze", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    (res,) = summary["resonances"]
    assert set(res) >= {"f_hz", "q", "alpha"}
    # the paper's empty bar: 3014 Hz, Q 1004, α = π f/Q ≈ 9.4 1/s
    # (tolerances ~10× the errors measured: 3.5e-9, 3.8e-6, 3.8e-6)
    assert res["f_hz"] == pytest.approx(3014.0, rel=5e-8)
    assert res["q"] == pytest.approx(1004.0, rel=5e-5)
    assert res["alpha"] == pytest.approx(math.pi * 3014.0 / 1004.0, rel=5e-5)


def test_toml_config_and_flag_override(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('points = 7\n[sweep]\nstart = 200.0\nstop = 900.0\nplan = "log"\n'
                   'cup_mass = 0.15\n')
    _, args = parse(["--config", str(cfg), "sweep"])
    assert (args.start, args.stop, args.points, args.plan) == (200.0, 900.0, 7, "log")
    _, args = parse(["--config", str(cfg), "sweep", "--points", "11"])
    assert args.points == 11 and args.start == 200.0
    _, args = parse(["sweep", "--config", str(cfg)])
    assert args.plan == "log"


def test_toml_unknown_key_is_refused(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[sweep]\nstrat = 100\n")
    assert main(["--config", str(cfg), "sweep"]) == 2
    assert "unknown key(s) ['strat']" in capsys.readouterr().err


def test_missing_config_file(capsys):
    assert main(["--config", "/nonexistent/x.toml", "sweep"]) == 2
    assert "no such file" in capsys.readouterr().err


def test_analyze_unreadable_file(tmp_path, capsys):
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    assert main(["analyze", str(bad)]) == 4
    assert "cannot read" in capsys.readouterr().err


def test_ringdown_command_finds_its_resonance(tmp_path, capsys):
    out = tmp_path / "rd.h5"
    assert main(["ringdown", "--scene", "empty", "--out", str(out), "--no-progress",
                 "--humidity", "0.43", "--temperature", "26.5"]) == 0
    text = capsys.readouterr().out
    assert "ring-down alpha" in text
    assert main(["analyze", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rd = summary["ringdown"]
    # α₀ = π f₀/Q₀ of the paper's empty bar (3014 Hz, Q 1004)
    assert rd["alpha"] == pytest.approx(math.pi * 3014.0 / 1004.0, rel=1e-4)  # (6.3e-6)
    assert rd["alpha_ratio"] == pytest.approx(1.0, abs=1e-4)  # (5.4e-6)
    from shaker_daq.storage import read_run

    assert read_run(out).sample["relative_humidity"] == 0.43


def test_bad_humidity(capsys):
    assert main(["bar-scan", "--humidity", "43"]) == 2
    assert "--humidity must be a fraction" in capsys.readouterr().err


def test_no_progress_bar_when_not_a_terminal(tmp_path, capfd):
    # progress on (the default), but stderr is a pipe here: no carriage-return bar lines
    assert main(["sweep", "--start", "100", "--stop", "1000", "--points", "8",
                 "--cup-mass", "0.15", "--out", str(tmp_path / "s.h5")]) == 0
    cap = capfd.readouterr()
    assert "\r" not in cap.err + cap.out and "pt/s" not in cap.err
    assert cap.out.startswith("CupSweep: complete (8 points")


@pytest.mark.parametrize("argv, msg", [
    # checked before the empty-cup calibration runs (no --cup-mass): nothing moves
    (["sweep", "--humidity", "2"], "--humidity must be a fraction in [0, 1]"),
    (["sweep", "--fill-height", "-1"], "--fill-height must be a finite value >= 0 m"),
    (["sweep", "--temperature", "nan"], "--temperature must be a finite temperature"),
    # checked before the bar scan that finds the frequency (no --frequency)
    (["ringdown", "--modes", "0"], "--modes must be at least 1"),
    (["ringdown", "--duration", "-2"], "--duration must be a positive finite number"),
])
def test_bad_input_refused_before_the_first_run(argv, msg, tmp_path, capsys):
    out = tmp_path / "never.h5"
    assert main([*argv, "--out", str(out), "--no-progress"]) == 2
    cap = capsys.readouterr()
    assert msg in cap.err and cap.out == "" and len(cap.err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []  # not even a calibration or scan file


@pytest.mark.parametrize("toml, msg", [
    ('start = "abc"\n', "`start` must be a number, got 'abc' (write it without quotes)"),
    ("[sweep]\npoints = 2.5\n", "`points` must be an integer, got 2.5"),
    ('no_progress = "yes"\n', "`no_progress` must be true or false, got 'yes'"),
    ('plan = "cubic"\n', "`plan` must be one of lin, log, adaptive; got 'cubic'"),
    ("seed = [1]\n", "`seed` must be an integer, got [1]"),
])
def test_toml_wrong_type_is_refused(toml, msg, tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    assert main(["--config", str(cfg), "sweep", "--out", str(tmp_path / "x.h5")]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"shaker-daq: error: --config {cfg}: {msg}."
    assert not (tmp_path / "x.h5").exists()


@pytest.mark.parametrize("command", ["analyze", "resume"])
@pytest.mark.parametrize("kind, msg", [
    ("missing", "no such file; check the path"),
    ("text", "not an HDF5 file; give a .h5 file written by shaker-daq"),
    ("folder", "it is a folder; give one of the .h5 files in it"),
    ("foreign", "is not a shaker-daq run file"),
])
def test_unreadable_files_one_line_exit_4(command, kind, msg, tmp_path, capsys):
    import h5py

    path = tmp_path / "f.h5"
    if kind == "text":
        path.write_text("not hdf5")
    elif kind == "folder":
        path = tmp_path
    elif kind == "foreign":
        with h5py.File(path, "w") as h5:
            h5["x"] = 1.0
    assert main([command, str(path)]) == 4
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"shaker-daq {command}: cannot read {path}: ") and msg in err
    assert len(err.splitlines()) == 1


def test_ringdown_n_modes_validated_in_the_api():
    import shaker_daq as sd

    with sd.Station.virtual("empty") as st:
        with pytest.raises(ValueError, match="`n_modes` must be an integer >= 1, got 0"):
            sd.RingDown(st, 3014.0, n_modes=0)


def test_outputs_checked_before_anything_moves(tmp_path, capsys):
    done = tmp_path / "done.h5"
    flags = ["--start", "100", "--stop", "200", "--points", "3", "--no-progress"]
    assert main(["sweep", *flags, "--cup-mass", "0.15", "--out", str(done)]) == 0
    before = done.read_bytes()
    capsys.readouterr()
    # an existing run is never replaced silently
    assert main(["sweep", *flags, "--cup-mass", "0.15", "--out", str(done)]) == 2
    assert "exists (an earlier run)" in capsys.readouterr().err and done.read_bytes() == before
    # one run, one file: the empty-cup calibration lives in the sweep's file
    assert main(["sweep", *flags, "--calibration-points", "3",
                 "--out", str(tmp_path / "new.h5")]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["done.h5", "new.h5"]
    capsys.readouterr()
    for out, msg in ((tmp_path / "no" / "x.h5", "no folder"), (tmp_path, "is a folder")):
        assert main(["bar-scan", *flags, "--plan", "lin", "--out", str(out)]) == 2
        assert msg in capsys.readouterr().err
    assert main(["sweep", *flags, "--cup-mass", "0.15", "--out", str(done), "--overwrite"]) == 0
    assert main(["demo", "--out", str(done / "sub")]) == 2  # a file where a folder should be
    assert "cannot create the output folder" in capsys.readouterr().err
