"""Third-party clients against the generator twin: operations ok / wrong / missing, and time.

PyMeasure 0.16 ``Agilent33500`` (every channel property, read then write-and-read-back, both
channels, plus the instrument-level methods) and QCoDeS ``Keysight33522B`` (connect with its
default arguments, ``snapshot(update=True)``, then every channel parameter set and read back)
drive the twin through ``rig.resource_manager.visalib``. An operation is

- *missing* if it times out or the twin queues -113 (undefined header),
- *wrong* if the reply does not parse, the read-back differs from what was written, or the twin
  queues any other error,
- *ok* otherwise.

Run: ``PYTHONPATH=$PWD python benchmarks/bench_clients.py``.
"""

from __future__ import annotations

import logging
import math
import time

from simulators import open_rig

#: Value written to each PyMeasure channel property, and the value read back.
PYMEASURE_VALUES = {
    "shape": ("SQU", "SQU"), "frequency": (1234.5, 1234.5), "amplitude": (0.5, 0.5),
    "amplitude_unit": ("VRMS", "VRMS"), "offset": (0.1, 0.1), "voltage_high": (0.3, 0.3),
    "voltage_low": (-0.2, -0.2), "phase": (45.0, 45.0), "square_dutycycle": (30.0, 30.0),
    "ramp_symmetry": (40.0, 40.0), "pulse_period": (1e-3, 1e-3), "pulse_hold": ("DCYC", "DCYC"),
    "pulse_width": (1e-4, 1e-4), "pulse_dutycycle": (20.0, 20.0),
    "pulse_transition": (1e-8, 1e-8), "output": (True, True), "output_load": ("INF", 9.9e37),
    "burst_state": (True, True), "burst_mode": ("GAT", "GAT"), "burst_period": (0.01, 0.01),
    "burst_ncycles": (7, 7), "arb_file": ('"INT:\\BUILTIN\\EXP_RISE.ARB"', None),
    "arb_advance": ("TRIG", "TRIG"), "arb_filter": ("STEP", "STEP"),
    "arb_srate": (1e5, 1e5),
}

#: Order of the writes (pulse width before period would be a settings conflict on a real
#: 33522B; the shape last so that the waveform-specific settings are all accepted).
_ORDER = list(PYMEASURE_VALUES)


def _errors(raw) -> list[str]:
    out = []
    for _ in range(30):
        reply = raw.query("SYST:ERR?").strip()
        if reply.startswith(("+0", "0")):
            break
        out.append(reply)
    return out


def _same(got, want) -> bool:
    if want is None:
        return got is not None
    if isinstance(want, float):
        try:
            return math.isclose(float(got), want, rel_tol=1e-9)
        except (TypeError, ValueError):
            return False
    return str(got).strip().strip('"').upper() == str(want).upper() or got == want


class Tally:
    """Counts of ok / wrong / missing operations, with the failures named."""

    def __init__(self):
        self.ok, self.wrong, self.missing = [], [], []

    def add(self, name, outcome, detail=""):
        getattr(self, outcome).append(f"{name}{': ' + detail if detail else ''}")

    def classify(self, name, raw, action):
        """Run `action()`; classify by its exception, result and the error queue."""
        try:
            good = action()
            error = None
        except Exception as exc:  # noqa: BLE001 - a client's failure is the datum here
            good, error = False, f"{type(exc).__name__}: {exc}"[:90]
        errs = _errors(raw)
        if error is not None and ("TMO" in error or "Timeout" in error or "timed out" in error):
            self.add(name, "missing", error)
        elif any(e.startswith("-113") for e in errs):
            self.add(name, "missing", errs[0])
        elif error is not None or errs or good is False:
            self.add(name, "wrong", error or (errs[0] if errs else "read-back differs"))
        else:
            self.add(name, "ok")

    def __str__(self):
        return f"{len(self.ok)} ok, {len(self.wrong)} wrong, {len(self.missing)} missing"


def _raw(rig):
    raw = rig.resource_manager.open_resource(rig.addresses["generator"], read_termination="\n",
                                             write_termination="\n", timeout=200)
    return raw


def pymeasure_ops(rig) -> Tally:
    """Every ``Agilent33500`` channel property (read; write, read back) on both channels."""
    from pymeasure.instruments.agilent import Agilent33500

    tally = Tally()
    raw = _raw(rig)
    gen = Agilent33500(rig.addresses["generator"], visa_library=rig.resource_manager.visalib,
                       timeout=200, read_termination="\n", write_termination="\n")
    raw.write("*RST;*CLS")
    for n in (1, 2):
        ch = gen.channels[n]
        for prop in _ORDER:
            tally.classify(f"ch{n}.{prop} read", raw, lambda p=prop, c=ch: getattr(c, p) is not None)
        for prop in _ORDER:
            value, back = PYMEASURE_VALUES[prop]

            def write_read(p=prop, v=value, b=back, ch=ch):
                setattr(ch, p, v)
                return _same(getattr(ch, p), b)

            tally.classify(f"ch{n}.{prop} write", raw, write_read)
    for name, action in (("id", lambda: "33522B" in gen.id), ("status", lambda: gen.status),
                         ("options", lambda: gen.options is not None),
                         ("complete", lambda: gen.complete.strip() == "1"),
                         ("next_error", lambda: gen.next_error is not None),
                         ("clear", lambda: gen.clear() or True),
                         ("reset", lambda: gen.reset() or True),
                         ("trigger", lambda: gen.trigger() or True),
                         ("phase_sync", lambda: gen.phase_sync() or True),
                         ("display", lambda: setattr(gen, "display", "HELLO") or True),
                         ("clear_display", lambda: gen.clear_display() or True),
                         ("trigger_source", lambda: (setattr(gen, "trigger_source", "BUS"),
                                                     gen.trigger_source == "BUS")[1]),
                         ("ext_trig_out", lambda: (setattr(gen, "ext_trig_out", True),
                                                   gen.ext_trig_out is True)[1]),
                         ("beep", lambda: gen.beep() or True)):
        tally.classify(name, raw, action)
    gen.adapter.close()
    raw.close()
    return tally


def qcodes_ops(rig) -> tuple[Tally, int, int, float]:
    """Connect ``Keysight33522B`` with its defaults, snapshot, set and read every parameter.

    Returns the tally, the snapshot's parameter count, its timeouts, and the virtual seconds
    the snapshot cost.
    """
    from qcodes.instrument import Instrument
    from qcodes.instrument_drivers.Keysight import Keysight33522B

    tally = Tally()
    raw = _raw(rig)
    logging.getLogger("qcodes").setLevel(logging.CRITICAL)
    Instrument.close_all()
    try:
        gen = Keysight33522B("gen_twin", rig.addresses["generator"],
                             visalib=rig.resource_manager.visalib, timeout=0.2)
    except Exception as exc:  # noqa: BLE001
        tally.add("connect", "missing", f"{type(exc).__name__}: {exc}"[:90])
        gen = Keysight33522B("gen_twin", rig.addresses["generator"],
                             visalib=rig.resource_manager.visalib, timeout=0.2,
                             device_clear=False)
    else:
        tally.add("connect", "ok")
    params = [p for sub in (gen.ch1, gen.ch2, gen.sync) for p in sub.parameters.values()]
    timeouts = 0
    t0 = rig.clock.time()
    for p in params:
        try:
            p.get()
        except Exception as exc:  # noqa: BLE001
            timeouts += "TMO" in str(exc) or "imeout" in str(exc)
    snap_cost = rig.clock.time() - t0
    _errors(raw)
    values = {"function_type": "SQU", "frequency_mode": "CW", "frequency": 2345.0,
              "phase": 30.0, "amplitude_unit": "VPP", "amplitude": 0.4, "offset": -0.1,
              "output": "ON", "ramp_symmetry": 60.0, "pulse_width": 2e-4,
              "trigger_source": "BUS", "trigger_slope": "NEG", "trigger_count": 3,
              "trigger_delay": 1e-3, "trigger_timer": 0.5, "output_polarity": "INV",
              "burst_state": "ON", "burst_mode": "Gated", "burst_ncycles": 5,
              "burst_phase": 90.0, "burst_polarity": "INV", "burst_int_period": 0.02,
              "source": 2}
    for p in params:
        if p.name not in values or not p.settable:
            continue
        v = values[p.name]

        def set_get(p=p, v=v):
            p.set(v)
            return _same(p.get(), float(v) if isinstance(v, int | float) else v)

        tally.classify(f"{p.instrument.short_name}.{p.name}", raw, set_get)
    gen.close()
    raw.close()
    return tally, len(params), timeouts, snap_cost


def main():
    t0, c0 = time.perf_counter(), time.process_time()
    with open_rig("empty", seed=0, noise=False) as rig:
        pm = pymeasure_ops(rig)
    with open_rig("empty", seed=0, noise=False) as rig:
        qc, n_params, timeouts, cost = qcodes_ops(rig)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f"PyMeasure Agilent33500: {pm}")
    for name in pm.wrong + pm.missing:
        print(f"    {name}")
    print(f"QCoDeS Keysight33522B: {qc}; snapshot of {n_params} parameters: {timeouts} "
          f"timeouts, {cost:.1f} s of virtual time")
    for name in qc.wrong + qc.missing:
        print(f"    {name}")
    print(f"({wall:.1f} s wall, {cpu:.1f} s CPU)")


if __name__ == "__main__":
    main()
