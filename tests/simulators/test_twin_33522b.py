"""The 33522B twin: the SCPI rules, the third-party clients, the fuzz, our driver in step.

Expected values come from the SCPI-99 / IEEE 488.2 rules and the 33500B programming reference
(reply format ``+1.000000000000000E+03``, out-of-range values set to the limit with -222),
not from the twin's code.
"""

import logging
import math
import random

import numpy as np
import pytest

from instruments import SignalGenerator
from simulators import open_rig
from simulators.keysight_33522b import Keysight33522B
from simulators.lab import Lab
from simulators.waveforms import harmonics


@pytest.fixture
def twin():
    return Keysight33522B(Lab(noise=False))


def ask(twin, message):
    replies = twin.execute(message.encode())
    return ";".join(r if isinstance(r, str) else r.decode() for r in replies)


def errors(twin):
    out = []
    while (e := ask(twin, "SYST:ERR?")) != '+0,"No error"':
        out.append(e)
    return out


# ---- parser rules --------------------------------------------------------------------------


def test_compound_message_keeps_the_header_path(twin):
    ask(twin, "SOUR2:FREQ 1234;VOLT 0.3")         # VOLT is SOUR2:VOLT (SCPI-99 §6.2.4)
    assert ask(twin, "SOUR2:VOLT?") == "+3.000000000000000E-01"
    assert ask(twin, "SOUR1:VOLT?") == "+1.000000000000000E-01"
    ask(twin, "SOUR2:VOLT:OFFS 0.1;HIGH 0.5")     # path SOUR2:VOLT
    high, low = ask(twin, "SOUR2:VOLT:HIGH?;LOW?").split(";")   # the low level is kept
    assert (float(high), float(low)) == pytest.approx((0.5, 0.1 - 0.3 / 2))
    ask(twin, "SOUR2:FREQ 10;:FREQ 20")           # a leading colon goes back to the root
    assert ask(twin, "SOUR2:FREQ?;:SOUR1:FREQ?") == \
        "+1.000000000000000E+01;+2.000000000000000E+01"
    assert errors(twin) == []
    ask(twin, "SOUR1:FREQ 5;SOUR1:VOLT 1")        # relative: SOUR1:SOUR1:VOLT is no header
    assert errors(twin) == ['-113,"Undefined header"']
    assert ask(twin, "*CLS;SOUR1:FREQ?;*OPC?") == "+5.000000000000000E+00;1"  # common: no path


@pytest.mark.parametrize(("command", "query", "reply"), [
    ("SOURce1:VOLTage:LEVel:IMMediate:AMPLitude 0.25", "VOLT?", "+2.500000000000000E-01"),
    ("OUTP1:STAT ON", "OUTPut1:STATe?", "1"),
    ("outp:sync 0", "OUTP:SYNC?", "0"),
    ("FREQ 1.5 KHZ", "FREQ?", "+1.500000000000000E+03"),
    ("FREQ 2MHZ", "FREQ?", "+2.000000000000000E+06"),      # M is mega for HZ
    ("VOLT 200 MV", "VOLT?", "+2.000000000000000E-01"),    # M is milli for V
    ("BURS:NCYC 10", "BURS:NCYC?", "+1.000000000000000E+01"),
    ("VOLT 0.3", "VOLT?", "+3.000000000000000E-01"),      # 16 digits, not 17
    ("FREQ MAX", "FREQ?", "+3.000000000000000E+07"),
    ("FREQ MIN", "FREQ?", "+1.000000000000000E-06"),
    ("FREQ DEF", "FREQ?", "+1.000000000000000E+03"),
    ("FUNC RAMP", "FREQ? MAX", "+2.000000000000000E+05"),
    ("OUTP:LOAD INF", "OUTP:LOAD?", "+9.900000000000000E+37"),
    ("OUTP:LOAD INF", "VOLT? MAX", "+2.000000000000000E+01"),  # 20 Vpp into high impedance
])
def test_forms_suffixes_and_limits(twin, command, query, reply):
    ask(twin, command)
    assert ask(twin, query) == reply
    assert errors(twin) == []


def test_out_of_range_is_set_to_the_limit_with_222(twin):
    ask(twin, "FREQ 40 MHZ")
    assert ask(twin, "FREQ?") == "+3.000000000000000E+07"
    assert errors(twin) == ['-222,"Data out of range"']
    ask(twin, "VOLT:OFFS 4.99")                   # with 0.1 Vpp the swing is 5 V: conflict
    assert float(ask(twin, "VOLT:OFFS?")) == pytest.approx(4.95)
    assert errors(twin) == ['-221,"Settings conflict"']
    ask(twin, "FUNC SIN;:FREQ 1e6;:FUNC TRI")     # triangle stops at 200 kHz
    assert ask(twin, "FREQ?") == "+2.000000000000000E+05"
    assert [e[:4] for e in errors(twin)] == ["-221"]


def test_nan_and_garbage_queue_errors_and_change_nothing(twin):
    before = dict(twin.state[1])
    for line in ("SOUR1:VOLT nan", "SOUR1:VOLT", "SOUR1:VOLT 1,2", "SOUR1:VOLT 1 KHZ",
                 "FUNC 3", "SOUR1:VOLT \"x\"", "\x00\xff\x80", "::", "*IDN", "*XYZ?"):
        ask(twin, line)
    codes = [int(e.split(",")[0]) for e in errors(twin)]
    assert codes == [-222, -109, -108, -131, -224, -104, -100, -102, -113, -113]
    assert twin.state[1] == before
    assert ask(twin, "*IDN?").startswith("Keysight Technologies,33522B")


def test_status_registers(twin):
    assert ask(twin, "*ESR?") == "128"            # power on
    ask(twin, "*ESE 60;*SRE 32;BOGUS")
    assert int(ask(twin, "*STB?")) == 4 | 32 | 64  # error queue, ESB, MSS
    assert ask(twin, "*ESR?") == "32"             # command error; reading clears it
    ask(twin, "*OPC")
    assert ask(twin, "*ESR?") == "1"
    ask(twin, "*CLS")
    assert ask(twin, "*STB?;SYST:ERR:COUN?;*TST?;:SYST:VERS?") == "0;+0;+0;1999.0"


def test_fuzz_10000_lines_leave_a_working_consistent_instrument(twin):
    rng = random.Random(0)
    words = ["SOUR", "SOURce2", "FREQ", "VOLT", "OFFS", "FUNC", "OUTP", "BURS", "NCYC",
             "TRIG", "LOAD", "HIGH", "LOW", "PULS", "WIDT", "SQU", "DCYC", "APPL", "*RST",
             "*OPC?", "SYST", "ERR?", "MIN", "MAX", "DEF", "INF", "NAN", "ON", "OFF", "SIN",
             "1e3", "-5", "0.3", "9e99", "1 KHZ", '"a"', "#15abcde", "?", ":", ";", ",", " "]
    seps = ["", ":", " ", ";", ","]
    for _ in range(10_000):
        if rng.random() < 0.1:
            line = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 20)))
        else:
            line = "".join(rng.choice(words) + rng.choice(seps)
                           for _ in range(rng.randrange(1, 8))).encode()
        twin.execute(line)
    assert ask(twin, "*IDN?").startswith("Keysight Technologies,33522B")
    for ch in (1, 2):
        st = twin.state[ch]
        swing = 10.0 if math.isinf(st["load"]) else 10.0 * st["load"] / (st["load"] + 50)
        assert abs(st["offset"]) + st["amplitude"] / 2 <= swing * (1 + 1e-9)
        assert 1e-6 <= st["frequency"] <= {"RAMP": 2e5, "TRI": 2e5}.get(st["function"], 3e7)
        # the lab holds what the twin says
        lab = twin.lab.generator[ch]
        assert (lab.function, lab.frequency_hz, lab.output) == \
            (st["function"], st["frequency"], st["output"])
    errors(twin)
    assert ask(twin, "*RST;FREQ?") == "+1.000000000000000E+03"


# ---- waveforms -------------------------------------------------------------------------


def test_square_and_triangle_harmonics_are_the_textbook_series():
    k, c, mean = harmonics("SQU", {"duty": 0.5}, 7)
    # +1 on the first half period: 4/(πk) sin(2πkx) for odd k -> cₖ = 4i/(πk)
    want = np.where(k % 2 == 1, 4j / (np.pi * k), 0)
    np.testing.assert_allclose(c, want, atol=1e-12)
    assert mean == pytest.approx(0.0)
    k, c, _ = harmonics("TRI", None, 5)
    # a triangle rising through 0: 8/π² Σ (−1)^((k−1)/2) sin(2πkx)/k²
    want = np.where(k % 2 == 1, 8j / np.pi ** 2 * (-1.0) ** ((k - 1) // 2) / k ** 2, 0)
    np.testing.assert_allclose(c, want, atol=1e-12)


def test_square_drives_the_lab_as_its_harmonics():
    lab = Lab(noise=False)
    g = lab.generator[1]
    g.update({"function": "SQU", "frequency_hz": 100.0, "amplitude_vpp": 2.0, "output": True,
              "shape": {"duty": 0.5}})
    v = lab.signals(["drive"], 51200.0, 5120)["drive"]
    # band-limited square at 25.6 kHz: the record's rms is that of 255 odd harmonics
    k = np.arange(1, 256, 2)
    assert np.sqrt(np.mean(v ** 2)) == pytest.approx(np.sqrt(np.sum((4 / np.pi / k) ** 2 / 2)),
                                                     rel=1e-6)


# ---- third-party clients ---------------------------------------------------------------

PYMEASURE = {
    "shape": ("SQU", "SQU"), "frequency": (1234.5, 1234.5), "amplitude": (0.5, 0.5),
    "amplitude_unit": ("VPP", "VPP"), "offset": (0.1, 0.1), "voltage_high": (0.4, 0.4),
    "voltage_low": (-0.2, -0.2), "phase": (45.0, 45.0), "square_dutycycle": (30.0, 30.0),
    "ramp_symmetry": (40.0, 40.0), "pulse_period": (1e-3, 1e-3), "pulse_hold": ("DCYC", "DCYC"),
    "pulse_width": (1e-4, 1e-4), "pulse_dutycycle": (20.0, 20.0),
    "pulse_transition": (1e-8, 1e-8), "output": (True, True), "output_load": (75, 75.0),
    "burst_state": (True, True), "burst_mode": ("GAT", "GAT"), "burst_period": (0.01, 0.01),
    "burst_ncycles": (7, 7.0), "arb_advance": ("TRIG", "TRIG"), "arb_filter": ("NORM", "NORM"),
    "arb_srate": (1e5, 1e5),
}


def _value_equal(got, want):
    if isinstance(want, float):
        return math.isclose(float(got), want, rel_tol=1e-12)
    return str(got).upper() == str(want).upper()


@pytest.mark.parametrize("n", [1, 2])
def test_pymeasure_every_property_reads_and_writes(n):
    from pymeasure.instruments.agilent import Agilent33500

    with open_rig("empty", noise=False) as rig:
        gen = Agilent33500(rig.addresses["generator"], visa_library=rig.resource_manager.visalib,
                           timeout=200, read_termination="\n", write_termination="\n")
        ch = gen.channels[n]
        for prop, (value, back) in PYMEASURE.items():
            assert getattr(ch, prop) is not None, prop
            setattr(ch, prop, value)
            assert _value_equal(getattr(ch, prop), back), prop
            assert gen.next_error[0] == 0, prop
        ch.arb_file = "EXP_FALL"                  # a built-in waveform, unquoted
        assert ch.arb_file == "\"EXP_FALL\""         # a query answers a quoted string
        assert gen.id.startswith("Keysight Technologies,33522B")
        assert (gen.status, gen.complete, gen.options) == ("0", "1", "0")
        ch.burst_state, gen.trigger_source = True, "BUS"
        ch.burst_mode = "TRIG"
        gen.trigger()                              # *TRG;*WAI fires the bus burst
        gen.check_errors()
        gen.adapter.close()


def test_qcodes_connects_with_defaults_and_snapshots_without_timeouts():
    from qcodes.instrument import Instrument
    from qcodes.instrument_drivers.Keysight import Keysight33522B as QCoDeS33522B

    logging.getLogger("qcodes").setLevel(logging.CRITICAL)
    Instrument.close_all()
    with open_rig("empty", noise=False) as rig:
        gen = QCoDeS33522B("twin", rig.addresses["generator"],
                           visalib=rig.resource_manager.visalib, timeout=1)
        try:
            t0 = rig.clock.time()
            snap = gen.snapshot(update=True)
            assert rig.clock.time() == t0                       # no timeout was spent
            values = [p["value"] for sub in snap["submodules"].values()
                      for p in sub["parameters"].values()]
            assert len(values) == 46 and None not in values
            gen.ch2.burst_ncycles(5)
            gen.ch2.burst_mode("Gated")
            gen.sync.source(2)
            assert (gen.ch2.burst_ncycles(), gen.ch2.burst_mode(), gen.sync.source()) == \
                (5, "Gated", 2)
            assert gen.ask("SYST:ERR?") == '+0,"No error"'
        finally:
            gen.close()


# ---- our driver and the table ------------------------------------------------------------


def test_our_driver_speaks_the_twins_table():
    with open_rig("empty", noise=False) as rig, \
            SignalGenerator(rig.resource_manager, rig.addresses["generator"]) as gen:
        twin = rig.instrument("generator").twin
        for ch in gen.channels:
            for name in ch.settings():
                value = getattr(ch, name)            # every query is in the table …
                setattr(ch, name, value)             # … and every command
                gen.check_errors()
                assert getattr(ch, name) == value
        # and the twin's state is what the driver set
        gen.channel(2).frequency = 3014.0
        assert twin.state[2]["frequency"] == 3014.0
