"""Qt panel (PySide6 + pyqtgraph, the ``gui`` extra): rig, plan, start / pause / abort, live plots.

The run happens in a worker thread (:class:`RunWorker` moved to a ``QThread``): the window
never freezes, points arrive through a queued signal, and pause / abort go through the
procedure's thread-safe :class:`~shaker_daq.control.RunControl`. Works offscreen
(``QT_QPA_PLATFORM=offscreen``); :meth:`Panel.save_screenshot` writes a PNG
(``shaker-daq panel --screenshot FILE.png`` for headless use).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from shaker_daq.bar import BarScan
from shaker_daq.control import RunControl
from shaker_daq.cup import CupSweep
from shaker_daq.plans import make_plan
from shaker_daq.settings import Settings
from shaker_daq.station import Station
from simulators.scenes import SCENES as SCENE_REGISTRY

__all__ = ["Panel", "RunWorker", "main"]

#: The virtual rig's quick scenes (:data:`simulators.scenes.SCENES`), the granular one first.
SCENES = tuple(sorted((n for n, s in SCENE_REGISTRY.items() if s.quick),
                      key=lambda n: (n != "granular", n)))
PROCEDURES = ("Cup sweep", "Bar scan")


def new_run_path(folder=None):
    """A run file name that does not exist yet: ``shaker-daq-panel-YYYYmmdd-HHMMSS[-n].h5``."""
    folder = folder or tempfile.gettempdir()
    stem = f"shaker-daq-panel-{time.strftime('%Y%m%d-%H%M%S')}"
    path, n = os.path.join(folder, stem + ".h5"), 1
    while os.path.exists(path):
        path, n = os.path.join(folder, f"{stem}-{n}.h5"), n + 1
    return path


class PlainAxis(pg.AxisItem):
    """An axis in one fixed unit (no automatic SI prefix or ×10ⁿ scale), black, with plain
    numbers (6, 8, 10, 20) as tick labels on a log scale."""

    def __init__(self, orientation):
        super().__init__(orientation)
        self.enableAutoSIPrefix(False)
        self.setPen("k")
        self.setTextPen("k")

    def tickStrings(self, values, scale, spacing):  # noqa: N802 - pyqtgraph's name
        if self.logMode:
            v = 10.0 ** np.asarray(values, float)
            if len(values) > 1 and np.ptp(values) > 1.0:
                # more than a decade: label 1, 2 and 5 × 10ⁿ only, so the labels do not overlap
                keep = np.isin(np.round(v / 10.0 ** np.floor(np.log10(v) + 1e-9), 6), (1, 2, 5))
                return [f"{x:.4g}" if k else "" for x, k in zip(v, keep, strict=True)]
            return [f"{x:.4g}" for x in v]
        return super().tickStrings(values, scale, spacing)


class RunWorker(QtCore.QObject):
    """Builds the station and the procedure in the worker thread and runs it."""

    point = QtCore.Signal(dict)
    finished = QtCore.Signal(object)
    failed = QtCore.Signal(str)

    def __init__(self, config, control):
        super().__init__()
        self.config = dict(config)
        self.control = control

    @QtCore.Slot()
    def run(self):
        cfg = self.config
        try:
            if cfg.get("generator"):
                station = Station.visa(cfg["generator"], cfg["scope"])
            else:
                station = Station.virtual(cfg["scene"], cfg.get("seed", 0))
        except Exception as exc:  # noqa: BLE001 - reported in the status line
            self.failed.emit(f"cannot open the rig: {type(exc).__name__}: {exc}")
            return
        try:
            plan = make_plan(cfg["plan"], cfg["start"], cfg["stop"], cfg["points"])
            settings = Settings(amplitude_vpp=cfg.get("amplitude", 1.0))
            common = dict(settings=settings, out=cfg.get("out"), control=self.control,
                          on_point=self._on_point)
            if cfg["procedure"] == "Bar scan":
                proc = BarScan(station, plan, contents=cfg.get("contents"), **common)
            else:
                proc = CupSweep(station, plan, cup_mass=cfg.get("cup_mass", 0.0),
                                contents=cfg.get("contents"), **common)
            result = proc.run()
        except Exception as exc:  # noqa: BLE001
            self.failed.emit(f"{type(exc).__name__}: {exc}")
            return
        finally:
            station.close()
        self.finished.emit(result)

    def _on_point(self, proc, index, values):
        keys = (("frequency", "accel_bar", "power") if isinstance(proc, BarScan)
                else ("frequency", "force", "accel", "effective_mass"))
        v = {k: values[k] for k in keys if k in values}
        v["index"] = index
        self.point.emit(v)


class Panel(QtWidgets.QMainWindow):
    """The acquisition panel."""

    def __init__(self, scene="granular", seed=0):
        super().__init__()
        self.setWindowTitle("shaker-daq")
        self.resize(1200, 760)
        self.control = None
        self.thread = None
        self.worker = None
        self.result = None
        self.data = {k: [] for k in ("frequency", "force", "accel", "effective_mass",
                                     "accel_bar", "power")}
        central = QtWidgets.QWidget()
        self.setCentralWidget(central)
        layout = QtWidgets.QHBoxLayout(central)
        layout.addWidget(self._controls(scene, seed), 0)
        self.plots = pg.GraphicsLayoutWidget()
        self.plots.setBackground("w")
        layout.addWidget(self.plots, 1)
        self._make_plots()
        self._set_running(False)

    # -- widgets ---------------------------------------------------------------------------
    def _controls(self, scene, seed):
        box = QtWidgets.QWidget()
        box.setFixedWidth(300)
        form = QtWidgets.QFormLayout(box)
        self.rig_combo = QtWidgets.QComboBox()
        self.rig_combo.addItems([f"virtual: {s}" for s in SCENES] + ["VISA instruments"])
        self.rig_combo.setCurrentIndex(SCENES.index(scene) if scene in SCENES else 0)
        self.rig_combo.currentIndexChanged.connect(self._rig_changed)
        form.addRow("rig", self.rig_combo)
        self.seed_spin = QtWidgets.QSpinBox()
        self.seed_spin.setRange(0, 2**31 - 1)
        self.seed_spin.setValue(int(seed))
        form.addRow("seed", self.seed_spin)
        self.gen_edit = QtWidgets.QLineEdit()
        self.gen_edit.setPlaceholderText("TCPIP0::...::INSTR")
        self.scope_edit = QtWidgets.QLineEdit()
        form.addRow("generator", self.gen_edit)
        form.addRow("scope", self.scope_edit)
        self.proc_combo = QtWidgets.QComboBox()
        self.proc_combo.addItems(PROCEDURES)
        self.proc_combo.currentIndexChanged.connect(self._procedure_changed)
        form.addRow("procedure", self.proc_combo)
        self.contents_combo = QtWidgets.QComboBox()
        self.contents_combo.addItems(["keep", "empty", "fill"])
        self.contents_combo.setToolTip("operator action before the run (virtual rig: sets the "
                                       "lab's medium)")
        form.addRow("contents", self.contents_combo)
        self.plan_combo = QtWidgets.QComboBox()
        self.plan_combo.addItems(["lin", "log", "adaptive"])
        form.addRow("plan", self.plan_combo)
        self.start_spin = self._freq_spin(100.0)
        self.stop_spin = self._freq_spin(10000.0)
        form.addRow("start (Hz)", self.start_spin)
        form.addRow("stop (Hz)", self.stop_spin)
        self.points_spin = QtWidgets.QSpinBox()
        self.points_spin.setRange(2, 100000)
        self.points_spin.setValue(200)
        form.addRow("points", self.points_spin)
        self.amp_spin = QtWidgets.QDoubleSpinBox()
        self.amp_spin.setRange(0.001, 10.0)
        self.amp_spin.setValue(1.0)
        self.amp_spin.setSuffix(" Vpp")
        form.addRow("amplitude", self.amp_spin)
        self.cup_mass_spin = QtWidgets.QDoubleSpinBox()
        self.cup_mass_spin.setDecimals(2)
        self.cup_mass_spin.setRange(0.0, 10000.0)
        self.cup_mass_spin.setValue(150.35)
        self.cup_mass_spin.setSuffix(" g")
        form.addRow("M_c", self.cup_mass_spin)
        self.out_edit = QtWidgets.QLineEdit(new_run_path())
        form.addRow("file", self.out_edit)
        buttons = QtWidgets.QHBoxLayout()
        self.start_button = QtWidgets.QPushButton("Start")
        self.pause_button = QtWidgets.QPushButton("Pause")
        self.abort_button = QtWidgets.QPushButton("Abort")
        self.start_button.clicked.connect(self.start)
        self.pause_button.clicked.connect(self.toggle_pause)
        self.abort_button.clicked.connect(self.abort)
        for b in (self.start_button, self.pause_button, self.abort_button):
            buttons.addWidget(b)
        form.addRow(buttons)
        self.status_label = QtWidgets.QLabel("idle")
        self.status_label.setWordWrap(True)
        form.addRow("status", self.status_label)
        self.count_label = QtWidgets.QLabel("0 points")
        form.addRow("", self.count_label)
        self._rig_changed()
        return box

    @staticmethod
    def _freq_spin(value):
        s = QtWidgets.QDoubleSpinBox()
        s.setRange(0.0, 2e7)
        s.setDecimals(2)
        s.setValue(value)
        return s

    def _make_plots(self):
        pen = pg.mkPen("k", width=1.5)
        sym = dict(symbol="o", symbolSize=4, symbolBrush="k", symbolPen=None)
        self.axes = []

        def add(row, col, title, ylabel, log_y=False):
            p = self.plots.addPlot(row=row, col=col, title=title,
                                   axisItems={"left": PlainAxis("left"),
                                              "bottom": PlainAxis("bottom")})
            p.setTitle(title, color="k")
            p.setLabel("bottom", "frequency (Hz)")
            p.setLabel("left", ylabel)
            p.showGrid(x=True, y=True, alpha=0.15)
            p.setLogMode(y=log_y)
            self.axes.append(p)
            return p.plot([], [], pen=pen, **sym)

        self.curves = {
            "force": add(0, 0, "force on the cup", "|F| (N)", log_y=True),
            "accel": add(0, 1, "cup acceleration", "|a| (m/s²)", log_y=True),
            "m1": add(1, 0, "M₁ = Re M̃ (Eq. def)", "M₁ (g)"),
            "m2": add(1, 1, "M₂ = Im M̃ (Eq. def)", "M₂ (g)"),
            "bar": add(2, 0, "bar response (Eq. power)", "P ∝ |a|²/ω² (dB re peak)"),
            "bar_abs": add(2, 1, "bar acceleration under the cavity", "|a| (m/s²)",
                           log_y=True),
        }

    def _set_log_x(self, log_x):
        """A log frequency axis on every plot for a log plan, linear otherwise."""
        for p in self.axes:
            p.setLogMode(x=log_x)

    # -- state -----------------------------------------------------------------------------
    def _rig_changed(self, *_):
        visa = self.rig_combo.currentText().startswith("VISA")
        self.gen_edit.setEnabled(visa)
        self.scope_edit.setEnabled(visa)
        self.seed_spin.setEnabled(not visa)

    def _procedure_changed(self, *_):
        if self.proc_combo.currentText() == "Bar scan":
            self.start_spin.setValue(2500.0)
            self.stop_spin.setValue(3500.0)
            self.plan_combo.setCurrentText("adaptive")
            self.points_spin.setValue(101)
        else:
            self.start_spin.setValue(100.0)
            self.stop_spin.setValue(10000.0)
            self.plan_combo.setCurrentText("lin")
            self.points_spin.setValue(200)

    def _set_running(self, running):
        self.start_button.setEnabled(not running)
        self.pause_button.setEnabled(running)
        self.abort_button.setEnabled(running)
        for w in (self.rig_combo, self.proc_combo, self.plan_combo, self.contents_combo,
                  self.start_spin,
                  self.stop_spin, self.points_spin, self.amp_spin, self.out_edit):
            w.setEnabled(not running)

    @property
    def running(self):
        return self.thread is not None

    @property
    def n_points(self):
        return len(self.data["frequency"])

    def config(self):
        """The run's configuration from the widgets."""
        text = self.rig_combo.currentText()
        cfg = {"procedure": self.proc_combo.currentText(), "plan": self.plan_combo.currentText(),
               "start": self.start_spin.value(), "stop": self.stop_spin.value(),
               "points": self.points_spin.value(), "amplitude": self.amp_spin.value(),
               "cup_mass": self.cup_mass_spin.value() * 1e-3, "seed": self.seed_spin.value(),
               "out": self.out_edit.text() or None}
        if text.startswith("VISA"):
            cfg["generator"] = self.gen_edit.text().strip()
            cfg["scope"] = self.scope_edit.text().strip()
        else:
            cfg["scene"] = text.split(": ", 1)[1]
        contents = self.contents_combo.currentText()
        cfg["contents"] = None if contents == "keep" else contents
        return cfg

    # -- actions ---------------------------------------------------------------------------
    def start(self):
        """Validate the plan, then start the run in a worker thread."""
        if self.running:
            return
        cfg = self.config()
        try:
            make_plan(cfg["plan"], cfg["start"], cfg["stop"], cfg["points"])
            if cfg.get("generator") == "" or cfg.get("scope") == "":
                raise ValueError("give both VISA addresses")
        except ValueError as exc:
            self.status_label.setText(f"refused: {exc}")
            return
        for v in self.data.values():
            v.clear()
        self._set_log_x(cfg["plan"] == "log")
        self._refresh()
        self.result = None
        self.control = RunControl()
        self.thread = QtCore.QThread(self)
        self.worker = RunWorker(cfg, self.control)
        self.worker.moveToThread(self.thread)
        self.thread.started.connect(self.worker.run)
        self.worker.point.connect(self._on_point)
        self.worker.finished.connect(self._on_finished)
        self.worker.failed.connect(self._on_failed)
        self.status_label.setText(f"running {cfg['procedure']} ({cfg['plan']} plan)")
        self._set_running(True)
        self.thread.start()

    def toggle_pause(self):
        """Pause before the next point, or resume."""
        if self.control is None:
            return
        if self.control.paused:
            self.control.resume()
            self.pause_button.setText("Pause")
            self.status_label.setText("running")
        else:
            self.control.pause()
            self.pause_button.setText("Resume")
            self.status_label.setText("paused")

    def abort(self):
        """Abort the run (outputs off, status aborted)."""
        if self.control is not None:
            self.control.abort("aborted from the panel")
            self.status_label.setText("aborting…")

    @QtCore.Slot(dict)
    def _on_point(self, v):
        for k in self.data:
            self.data[k].append(v.get(k, np.nan))
        self._refresh()

    def _refresh(self):
        f = np.asarray(self.data["frequency"], float)
        o = np.argsort(f)
        f = f[o]

        def col(name):
            return np.asarray(self.data[name], complex)[o] if len(f) else np.array([])

        if len(f) and not np.all(np.isnan(col("force").real)):
            self.curves["force"].setData(f, np.abs(col("force")))
            self.curves["accel"].setData(f, np.abs(col("accel")))
            m = col("effective_mass") * 1e3  # kg → g
            self.curves["m1"].setData(f, m.real)
            self.curves["m2"].setData(f, m.imag)
        elif not len(f):
            for c in self.curves.values():
                c.setData([], [])
        if len(f) and not np.all(np.isnan(col("accel_bar").real)):
            p = np.asarray(self.data["power"], float)[o]
            ref = np.nanmax(p) if np.nanmax(p) > 0 else 1.0
            self.curves["bar"].setData(f, 10 * np.log10(np.maximum(p / ref, 1e-8)))
            self.curves["bar_abs"].setData(f, np.abs(col("accel_bar")))
        self.count_label.setText(f"{len(f)} points")

    def _finish_thread(self):
        out = self.out_edit.text()
        if out and os.path.exists(out):  # the next run goes to a new file
            self.out_edit.setText(new_run_path(os.path.dirname(out) or os.curdir))
        if self.thread is not None:
            self.thread.quit()
            self.thread.wait(10000)
            self.thread = None
            self.worker = None
        self.pause_button.setText("Pause")
        self._set_running(False)

    @QtCore.Slot(object)
    def _on_finished(self, result):
        self.result = result
        msg = f"{result.status}: {result.n_points} points"
        if result.message:
            msg += f" — {result.message}"
        hp = result.results.get("half_power") if result.results else None
        if hp:
            msg += f"; f_R = {hp['f_hz']:.2f} Hz, Q = {hp['q']:.0f}"
        self.status_label.setText(msg)
        self._finish_thread()

    @QtCore.Slot(str)
    def _on_failed(self, message):
        self.status_label.setText(f"failed: {message}")
        self._finish_thread()

    def save_screenshot(self, path):
        """Save the window as a PNG; returns the path."""
        QtWidgets.QApplication.processEvents()
        if not self.grab().save(str(path)):
            raise OSError(f"could not write the screenshot {path}")
        return path

    def closeEvent(self, event):  # noqa: N802 - Qt's name
        if self.control is not None:
            self.control.abort("window closed")
        self._finish_thread()
        super().closeEvent(event)


#: Qt platforms that need no display server.
HEADLESS_PLATFORMS = ("offscreen", "minimal", "vnc", "linuxfb", "eglfs")


def no_display_reason(environ=None):
    """Why Qt cannot open a window here (a one-line message), or None when it can.

    On Linux Qt needs an X11 or Wayland display, or a headless platform plugin
    (``QT_QPA_PLATFORM=offscreen``); without one it aborts the process (SIGABRT) when the
    application object is created, so this is checked first.
    """
    env = os.environ if environ is None else environ
    if not sys.platform.startswith("linux"):
        return None
    platform = env.get("QT_QPA_PLATFORM", "").split(":", 1)[0]
    if platform in HEADLESS_PLATFORMS or env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"):
        return None
    return ("no display: DISPLAY and WAYLAND_DISPLAY are unset; run it in a desktop session, "
            "or headless with QT_QPA_PLATFORM=offscreen or --screenshot FILE.png")


def main(scene="granular", seed=0, screenshot=None, points=60):
    """Open the panel; with `screenshot`, run a short sweep headless, save a PNG and exit.

    Returns the exit code: 2 (with a one-line message on stderr) when there is no display.
    """
    if screenshot:
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    reason = no_display_reason()
    if reason and QtWidgets.QApplication.instance() is None:
        print(f"shaker-daq panel: {reason}", file=sys.stderr)
        return 2
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(sys.argv[:1])
    panel = Panel(scene=scene, seed=seed)
    panel.show()
    if not screenshot:
        return app.exec()
    panel.points_spin.setValue(int(points))
    panel.start()
    loop = QtCore.QEventLoop()
    timer = QtCore.QTimer()
    timer.setInterval(50)
    timer.timeout.connect(lambda: loop.quit() if not panel.running else None)
    timer.start()
    QtCore.QTimer.singleShot(120000, loop.quit)
    loop.exec()
    timer.stop()
    panel.save_screenshot(screenshot)
    print(f"wrote {screenshot} ({panel.n_points} points; {panel.status_label.text()})")
    panel.close()
    return 0
