"""The Qt panel, offscreen (pytest-qt): start a sweep, points arrive, pause, abort, screenshot."""

import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from shaker_daq.panel import Panel  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def test_panel_start_pause_abort_screenshot(qtbot, tmp_path):
    panel = Panel(scene="granular", seed=0)
    qtbot.addWidget(panel)
    panel.show()
    panel.out_edit.setText(str(tmp_path / "panel.h5"))
    panel.points_spin.setValue(3000)
    panel.start()
    assert panel.running
    # points arrive on the plot while the window stays responsive
    qtbot.waitUntil(lambda: panel.n_points >= 5, timeout=60000)
    xs, _ = panel.curves["m1"].getData()
    assert xs is not None and len(xs) >= 5
    panel.toggle_pause()
    assert panel.status_label.text() == "paused"
    # points already queued to the window, and the one being measured when pause was
    # pressed, may still land (give them time: ~10 ms a point idle, up to ~1 s on 2 cores
    # shared by many processes); then nothing more
    qtbot.wait(1500)
    held = panel.n_points
    qtbot.wait(1500)
    assert panel.n_points == held
    assert panel.running
    panel.abort()
    qtbot.waitUntil(lambda: not panel.running, timeout=30000)
    assert panel.result is not None
    assert panel.result.status == "aborted"
    assert panel.result.n_points == panel.n_points < 3000
    assert panel.status_label.text().startswith("aborted")
    shot = tmp_path / "panel.png"
    panel.save_screenshot(shot)
    assert shot.stat().st_size > 10000
    with open(shot, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_panel_refuses_bad_plan(qtbot):
    panel = Panel()
    qtbot.addWidget(panel)
    panel.start_spin.setValue(5000.0)
    panel.stop_spin.setValue(100.0)
    panel.start()
    assert not panel.running
    assert panel.status_label.text().startswith("refused")


def test_panel_axes_in_grams_hertz_and_log_for_a_log_plan(qtbot, tmp_path):
    panel = Panel(scene="granular", seed=0)
    qtbot.addWidget(panel)
    panel.out_edit.setText(str(tmp_path / "log.h5"))
    panel.plan_combo.setCurrentText("log")
    panel.points_spin.setValue(4)
    panel.start()
    qtbot.waitUntil(lambda: not panel.running, timeout=120000)
    assert panel.result.ok, panel.result.message
    # M₁, M₂ drawn in grams: the run's M̃ (kg) × 1000
    _, m1 = panel.curves["m1"].getData()
    np.testing.assert_allclose(np.sort(m1), np.sort(panel.result.points["effective_mass"].real)
                               * 1e3, rtol=1e-12)
    for plot in panel.axes:
        bottom, left = plot.getAxis("bottom"), plot.getAxis("left")
        # one fixed unit per axis, written in the label (no "kg (×0.001)", no kHz/Hz mix)
        assert bottom.labelText == "frequency (Hz)"
        assert not bottom.autoSIPrefix and not left.autoSIPrefix
        assert left.labelText.endswith(")"), left.labelText
        assert plot.getViewBox().state["logMode"][0]  # log frequency axis for a log plan
    assert panel.axes[2].getAxis("left").labelText == "M₁ (g)"
    # the next run goes to a new file, not onto the finished one
    assert panel.out_edit.text() != str(tmp_path / "log.h5")


def test_no_display_is_reported_not_aborted():
    from shaker_daq.panel import no_display_reason

    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is for Linux (X11 / Wayland)")
    assert "no display" in no_display_reason({})
    assert no_display_reason({"DISPLAY": ":0"}) is None
    assert no_display_reason({"WAYLAND_DISPLAY": "wayland-0"}) is None
    assert no_display_reason({"QT_QPA_PLATFORM": "offscreen"}) is None
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    env["PYTHONPATH"] = str(ROOT)
    proc = subprocess.run([sys.executable, "-c", "import sys; from shaker_daq.cli import main; "
                           "sys.exit(main(['panel']))"], env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr  # was SIGABRT (134) inside Qt
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no display" in lines[0] and "QT_QPA_PLATFORM" in lines[0]
