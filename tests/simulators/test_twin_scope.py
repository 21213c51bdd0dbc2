"""The InfiniiVision twin through raw SCPI: timebase, trigger position, quantisation, formats.

Expected values follow from the programmer's guide's definitions (10 horizontal and 8
vertical divisions, the reference point one division from the left with LEFT, the preamble's
V = (code − yref)·yinc + yorig) and from the lab's drive, not from the twin's code.
"""

import numpy as np
import pytest

from simulators import open_rig


@pytest.fixture
def rig():
    with open_rig("empty", seed=2, noise=False) as r:
        yield r


def _open(rig, role):
    return rig.resource_manager.open_resource(rig.addresses[role], read_termination="\n",
                                              write_termination="\n", timeout=300)


def _block(res, command, dtype):
    with res.read_termination_context(None):
        return res.query_binary_values(command, datatype=dtype, container=np.ndarray,
                                       is_big_endian=False, expect_termination=False)


def _setup(rig, f=250.0, vpp=1.0):
    gen = _open(rig, "generator")
    gen.write(f"SOUR1:FREQ {f}")
    gen.write(f"SOUR1:VOLT {vpp}")
    gen.write("OUTP1 ON")
    scope = _open(rig, "scope")
    for command in (":TIM:RANG 0.02", ":TIM:REF LEFT", ":TIM:POS 0.002", ":WAV:POIN:MODE MAX",
                    ":WAV:POIN 4000", ":TRIG:EDGE:SOUR EXT", ":TRIG:EDGE:LEV 1.5",
                    ":TRIG:SWE NORM", ":CHAN1:SCAL 0.5", ":WAV:SOUR CHAN1",
                    ":WAV:BYT LSBF", ":WAV:UNS 1"):
        scope.write(command)
    return gen, scope


def test_identity_and_timebase_points_relation(rig):
    scope = _open(rig, "scope")
    assert scope.query("*IDN?").startswith("KEYSIGHT TECHNOLOGIES,DSO-X 4024A")
    scope.write(":TIM:SCAL 1e-3")
    assert float(scope.query(":TIM:RANG?")) == pytest.approx(1e-2)      # 10 divisions
    # four channels on: half of 4 Mpts over the 10 ms record (below 5 GSa/s)
    assert float(scope.query(":ACQ:SRAT?")) == pytest.approx(4e6 / 1e-2 / 2)
    scope.write(":WAV:POIN:MODE MAX;:WAV:POIN 2000")
    assert int(scope.query(":WAV:POIN?")) == 2000
    assert float(scope.query(":WAV:XINC?")) == pytest.approx(1e-2 / 2000)
    scope.write(":CHAN2:RANG 4")
    assert float(scope.query(":CHAN2:SCAL?")) == pytest.approx(0.5)     # 8 divisions
    assert scope.query("SYST:ERR?") == '+0,"No error"'


def test_preamble_position_and_the_drive_phase(rig):
    f = 250.0
    gen, scope = _setup(rig, f)
    scope.write(":SINGle")
    assert scope.query("*OPC?") == "1"
    fields = scope.query(":WAV:PRE?").split(",")
    assert len(fields) == 10
    fmt, kind, points, count = (int(v) for v in fields[:4])
    xinc, xorig, xref, yinc, yorig, yref = (float(v) for v in fields[4:])
    assert (fmt, kind, points, count) == (0, 0, 4000, 1)                # BYTE, NORMal
    assert xinc == pytest.approx(0.02 / 4000)
    assert xorig == pytest.approx(0.002 - 0.1 * 0.02)                   # LEFT: 1 div
    scope.write(":WAV:FORM WORD")
    codes = _block(scope, ":WAV:DATA?", "H")
    t = xorig + np.arange(points) * xinc
    volts = (codes.astype(float) - 32768) * (4.0 / 65536) + 0.0
    # the drive monitor is not cabled; channel 1 carries the force, in phase with the drive:
    # compare with the lab's force at the SYNC's phase (t = 0 at a rising zero of the drive)
    want = 0.5j * rig.lab.cup_response(2 * np.pi * f)[0] * rig.lab.sensors["force"].sensitivity
    x = 2 * np.mean(volts * np.exp(2j * np.pi * f * t))                 # 5 whole cycles
    assert abs(x - want) / abs(want) < 0.02                             # 8-bit quantisation
    assert scope.query("SYST:ERR?") == '+0,"No error"'


def test_quantisation_bits_and_formats_agree(rig):
    gen, scope = _setup(rig)
    levels = {}
    for kind in ("NORM", "HRES"):
        scope.write(f":ACQ:TYPE {kind}")
        scope.write(":DIGitize")
        scope.write(":WAV:FORM WORD")
        words = _block(scope, ":WAV:DATA?", "H")
        levels[kind] = np.unique(words).size
        scope.write(":WAV:FORM BYTE")
        byte = _block(scope, ":WAV:DATA?", "B")
        np.testing.assert_array_equal(byte, words >> 8)                 # one record, 2 formats
        scope.write(":WAV:FORM ASC")
        with scope.read_termination_context(None):
            raw = scope.query_binary_values(":WAV:DATA?", datatype="s", container=bytes,
                                            expect_termination=False)
        ascii_volts = np.array([float(v) for v in raw.decode().split(",")])
        np.testing.assert_allclose(ascii_volts, (words.astype(float) - 32768) * 4.0 / 65536,
                                   atol=1e-5)
        if kind == "NORM":
            assert np.all(words % 256 == 0)                             # 8 bits
    assert levels["HRES"] > 2 * levels["NORM"]                          # more bits
    assert scope.query("SYST:ERR?") == '+0,"No error"'


def test_clipped_samples_read_the_extreme_codes(rig):
    gen, scope = _setup(rig, vpp=4.0)
    scope.write(":CHAN1:SCAL 1e-3")                                     # ±4 mV screen
    scope.write(":DIGitize;:WAV:FORM WORD")
    codes = _block(scope, ":WAV:DATA?", "H")
    assert codes.min() == 0 and codes.max() == 65535


def test_normal_sweep_waits_for_the_sync(rig):
    gen, scope = _setup(rig)
    gen.write("OUTP1 OFF")
    scope.write(":SINGle")
    assert int(scope.query(":OPER:COND?")) & 8                          # still running
    assert scope.query(":TER?") == "+0"
    gen.write("OUTP1 ON")
    assert int(scope.query(":OPER:COND?")) & 8 == 0                     # triggered, stopped
    assert scope.query(":TER?") == "+1" and scope.query(":TER?") == "+0"


def test_scope_twin_survives_garbage(rig):
    scope = _open(rig, "scope")
    rng = np.random.default_rng(3)
    words = [":CHAN1", ":CHAN9", ":TIM", "SCAL", "RANG", ":WAV", "DATA?", "PRE?", "POIN",
             ":TRIG", "SOUR", "EXT", "1e-3", "NAN", "MAX", ";", ":", " ", ","]
    for _ in range(300):
        line = "".join(rng.choice(words, rng.integers(1, 6)))
        scope.write(line)
        scope.clear()                                                   # drop any reply
    assert scope.query("*IDN?").startswith("KEYSIGHT")


def test_digitize_acquires_the_listed_channels(rig):
    gen, scope = _setup(rig)
    scope.write(":DIGitize CHANnel2,CHAN3")
    scope.write(":WAV:SOUR CHAN3")
    assert int(scope.query(":WAV:PRE?").split(",")[2]) == 4000
    scope.write(":WAV:SOUR CHAN1;:WAV:DATA?")              # not acquired: no block, -230
    assert scope.query("SYST:ERR?").startswith("-230")
    scope.write(":DIGitize EXT")
    assert scope.query("SYST:ERR?") == '-224,"Illegal parameter value"'
