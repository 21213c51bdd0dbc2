"""Twin of the glove box's hygrometer: a humidity/temperature transmitter with two 0–1 V outputs,
each read by a Keysight 34465A-compatible DMM.

The command table is ``simulators/yaml/dmm.yaml`` (two devices, ``dmm_humidity`` and
``dmm_temperature``, each with its transmitter output's true scaling under ``transmitter``);
this module holds the transmitter physics and the handlers the serving layer
(:mod:`simulators.visa_library`) calls for ``CONF:VOLT[:DC]``, ``CONF?``, ``MEAS:VOLT[:DC]?``
and ``READ?``.

The transmitter reads the air of the lab's glove box (``lab.environment.box``, a
:class:`simulators.glovebox.GloveBox`) at the lab clock's time, or the room
(:data:`ROOM`) when the rig is not in a box. Its output is linear, V = (x − x₀)/(x₁ − x₀) volts
for x between the values x₀ at 0 V and x₁ at 1 V, held within 0–1 V. A reading takes NPLC
power-line cycles (60 Hz) of virtual time and is rounded to the DMM's resolution at that
NPLC; on autorange the DMM takes the lowest range that holds the value (ranges hold 120 %).
"""

from __future__ import annotations

import re

import numpy as np

__all__ = ["HANDLERS", "ROOM", "transmitter_volts", "RANGES", "LINE_FREQUENCY_HZ",
           "resolution"]

#: The room outside the box (fraction, °C).
ROOM = {"humidity": 0.40, "temperature": 22.0}
#: DC voltage ranges of the 34465A, V (each reads up to 120 % of full scale).
RANGES = (0.1, 1.0, 10.0, 100.0, 1000.0)
#: Power-line frequency setting the integration time, Hz.
LINE_FREQUENCY_HZ = 60.0
#: Reading resolution in parts of the range per NPLC (34465A datasheet, approximate).
_RESOLUTION_PPM = {100.0: 0.03, 10.0: 0.1, 1.0: 0.3, 0.2: 0.7, 0.06: 1.5, 0.02: 3.0,
                   0.006: 6.0, 0.002: 15.0, 0.001: 30.0}
#: The 34465A's overload reading.
OVERLOAD = 9.9e37


def resolution(range_v, nplc):
    """Smallest reading step, V, on `range_v` at `nplc`."""
    return range_v * _RESOLUTION_PPM[float(nplc)] * 1e-6


def _air(lab):
    env = getattr(lab, "environment", None)
    box = getattr(env, "box", None)
    if box is None:
        return ROOM["humidity"], ROOM["temperature"]
    return box.humidity(lab.clock.time()), box.temperature_c


def transmitter_volts(lab, transmitter):
    """Output (V) of the transmitter output described by `transmitter` (the YAML's dict)."""
    humidity, temperature = _air(lab)
    quantity = transmitter["quantity"]
    value = 100.0 * humidity if quantity == "humidity" else temperature
    x0, x1 = float(transmitter["at_0v"]), float(transmitter["at_1v"])
    return float(np.clip((value - x0) / (x1 - x0), 0.0, 1.0))


def _fmt(x):
    return f"{x:+.8E}"


def _set(sim, name, value):
    sim.device._properties[name].set_value(str(value))


def _configure(sim, args):
    """Apply ``[range|AUTO|MIN|MAX|DEF][,resolution]``; False (and an error queued) if bad."""
    if not args:
        _set(sim, "autorange", 1)
        _set(sim, "function", "VOLT")
        return True
    first = args.split(",")[0].strip().upper()
    if first in ("AUTO", "DEF"):
        _set(sim, "autorange", 1)
    else:
        value = {"MIN": RANGES[0], "MAX": RANGES[-1]}.get(first)
        if value is None:
            try:
                value = float(re.sub(r"\s*(MV|V)$", "", first)) * (1e-3 if first.endswith("MV")
                                                                     else 1.0)
            except ValueError:
                sim.queue_error("illegal_parameter")
                return False
        fits = [r for r in RANGES if abs(value) <= r * (1 + 1e-12)]
        if not fits or not np.isfinite(value):
            sim.queue_error("data_out_of_range")
            return False
        _set(sim, "range", fits[0])
        _set(sim, "autorange", 0)
    _set(sim, "function", "VOLT")
    return True


def _reading(sim):
    lab = sim.library.lab
    with lab.lock:
        nplc = float(sim.prop("nplc"))
        lab.clock.sleep(nplc / LINE_FREQUENCY_HZ)
        v = transmitter_volts(lab, sim.definition["transmitter"])
    if int(sim.prop("autorange")):
        rng = next((r for r in RANGES if abs(v) <= 1.2 * r), RANGES[-1])
    else:
        rng = float(sim.prop("range"))
    if abs(v) > 1.2 * rng:
        return _fmt(OVERLOAD)
    step = resolution(rng, nplc)
    return _fmt(round(v / step) * step)


def _h_configure(sim, m):
    _configure(sim, (m.group(1) or "").strip())
    return None


def _h_configuration(sim, m):
    rng = float(sim.prop("range"))
    return f'"VOLT {_fmt(rng)},{_fmt(resolution(rng, float(sim.prop("nplc"))))}"'


def _h_measure(sim, m):
    if not _configure(sim, (m.group(1) or "").strip()):
        return None
    return _reading(sim)


def _h_read(sim, m):
    return _reading(sim)


#: Handler names of ``dmm.yaml``'s ``dynamic:`` entries.
HANDLERS = {
    "dmm_configure": _h_configure,
    "dmm_configuration": _h_configuration,
    "dmm_measure": _h_measure,
    "dmm_read": _h_read,
}
