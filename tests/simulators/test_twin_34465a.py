"""The 34465A twin on its own (no rig): ranges, NPLC, resolution, INIT/FETC?, *RST.

Expected values come from the 34465A's documented behaviour (ranges 0.1–1000 V with 120 %
over-range, the overload reading +9.9E+37, reading step = range × ppm(NPLC), NPLC/60 s per
reading), worked by hand, not from the twin's code.
"""

import threading

import pytest

from simulators.clock import VirtualClock
from simulators.keysight_34465a import Keysight34465A


class _Lab:
    """What the twin needs of a lab: a clock and a lock."""

    def __init__(self):
        self.clock = VirtualClock()
        self.lock = threading.RLock()


def make(volts):
    return Keysight34465A(_Lab(), source=lambda lab: volts)


def ask(twin, message):
    return ";".join(twin.execute(message.encode()))


def errors(twin):
    out = []
    while (e := ask(twin, "SYST:ERR?")) != '+0,"No error"':
        out.append(e)
    return out


def test_defaults_and_reset():
    twin = make(0.0)
    # 10 V, autorange, 10 PLC (`:` back to the root: the path after RANG:AUTO? is VOLT:RANG)
    assert ask(twin, "VOLT:RANG?;RANG:AUTO?;:VOLT:NPLC?") == \
        "+1.00000000E+01;1;+1.00000000E+01"
    assert ask(twin, 'FUNC?') == '"VOLT"'
    ask(twin, "SENS:VOLT:DC:RANG 1;NPLC 100")
    assert ask(twin, "VOLT:RANG:AUTO?") == "0"        # a range switches autorange off
    ask(twin, "*RST")
    assert ask(twin, "VOLT:RANG?;RANG:AUTO?;:VOLT:NPLC?") == \
        "+1.00000000E+01;1;+1.00000000E+01"
    assert errors(twin) == []


def test_range_takes_the_lowest_that_holds_the_value():
    twin = make(0.0)
    for value, expected in (("0.05", 0.1), ("2", 10.0), ("150 MV", 1.0), ("1000", 1000.0),
                            ("MIN", 0.1), ("MAX", 1000.0)):
        ask(twin, f"VOLT:RANG {value}")
        assert float(ask(twin, "VOLT:RANG?")) == expected, value
    ask(twin, "VOLT:RANG 1001")
    assert errors(twin) == ['-222,"Data out of range"']
    assert float(ask(twin, "VOLT:RANG?")) == 1000.0   # unchanged


def test_nplc_values():
    twin = make(0.0)
    ask(twin, "VOLT:NPLC 3")
    ask(twin, "VOLT:NPLC 200")
    assert errors(twin) == ['-224,"Illegal parameter value"', '-222,"Data out of range"']
    assert ask(twin, "VOLT:NPLC? MIN;NPLC? MAX") == "+1.00000000E-03;+1.00000000E+02"


def test_reading_time_resolution_autorange_overload():
    twin = make(0.4321234567)
    t0 = twin.lab.clock.time()
    # autorange picks 1 V (0.43 V > 120 % of 0.1 V); 10 PLC: 0.1 ppm of 1 V = 1e-7 V steps
    assert ask(twin, "READ?") == "+4.32123500E-01"
    assert twin.lab.clock.time() - t0 == pytest.approx(10 / 60)
    assert float(ask(twin, "VOLT:RANG?")) == 1.0
    # 0.02 PLC on the 10 V range: 3 ppm of 10 V = 3e-5 V steps; 0.02/60 s
    assert ask(twin, "CONF:VOLT:DC 10;:VOLT:NPLC 0.02;:READ?") == "+4.32120000E-01"
    assert ask(twin, "CONF:VOLT:DC 0.1;:READ?") == "+9.90000000E+37"     # overload
    assert make(0.119).execute(b"CONF:VOLT:DC 0.1;:READ?") == ["+1.19000000E-01"]  # < 120 %


def test_configure_resolution_sets_nplc():
    twin = make(0.25)
    # 1 µV on the 1 V range: the fastest NPLC with a step ≤ 1 ppm is 0.2 (0.7 ppm);
    # 0.25 V / 0.7 µV = 357142.86 steps -> 357143 × 0.7 µV = 0.2500001 V
    assert ask(twin, "MEAS:VOLT:DC? 1,1E-6") == "+2.50000100E-01"
    assert ask(twin, "VOLT:NPLC?") == "+2.00000000E-01"
    assert ask(twin, "CONF?") == '"VOLT +1.00000000E+00,+7.00000000E-07"'
    ask(twin, "CONF:VOLT:DC 1,1E-9")                  # finer than 100 PLC's 0.03 ppm
    assert errors(twin) == ['-222,"Data out of range"']


def test_init_fetch():
    twin = make(0.5)
    ask(twin, "FETC?")
    assert errors(twin) == ['-230,"Data corrupt or stale"']
    ask(twin, "INIT")
    assert ask(twin, "FETC?;FETC?") == "+5.00000000E-01;+5.00000000E-01"
    ask(twin, "CONF:VOLT:DC")                         # a new configuration clears memory
    ask(twin, "FETC?")
    assert errors(twin) == ['-230,"Data corrupt or stale"']
    ask(twin, 'FUNC "CURR"')
    assert errors(twin) == ['-224,"Illegal parameter value"']
