"""The pyvisa-sim serving layer, through plain pyvisa only (no drivers)."""

import threading
import time

import numpy as np
import pytest
from pyvisa.errors import VisaIOError

from simulators import open_rig
from simulators.visa_library import FALLTHROUGH


@pytest.fixture
def rig():
    with open_rig("empty", seed=0, noise=False) as r:
        yield r


def _open(rig, role, timeout=200):
    return rig.resource_manager.open_resource(
        rig.addresses[role], read_termination="\n", write_termination="\n", timeout=timeout)


def test_plain_pyvisa_idn_freq_error_queue(rig):
    assert set(rig.resource_manager.list_resources()) == set(rig.addresses.values())
    gen = _open(rig, "generator")
    assert gen.query("*IDN?").startswith("Keysight Technologies,33522B")
    gen.write("SOUR1:FREQ 1234.5")
    assert float(gen.query("SOUR1:FREQ?")) == 1234.5
    assert gen.query("SYST:ERR?") == '+0,"No error"'
    # the setting reached the physics
    assert rig.lab.generator[1].frequency_hz == 1234.5
    daq = _open(rig, "acquisition")
    assert daq.query("*IDN?").startswith("Virtual Rig")


@pytest.mark.parametrize(
    ("command", "query", "expected"),
    [
        ("FREQ 250", "SOUR1:FREQ?", 250.0),                        # implied SOURce1
        ("SOURce2:FREQuency 3.014e3", "SOUR2:FREQ?", 3014.0),      # long forms
        (":sour2:volt:offs -0.25", "SOUR2:VOLT:OFFS?", -0.25),     # lower case, leading colon
        ("SOUR1:VOLT +2.5", "SOUR1:VOLT?", 2.5),                   # signed number
        ("OUTPut2 ON", "OUTP2?", 1.0),
        ("OUTP ON", "OUTP1?", 1.0),
    ],
)
def test_scpi_forms_accepted(rig, command, query, expected):
    gen = _open(rig, "generator")
    gen.write(command)
    assert float(gen.query(query)) == expected
    assert gen.query("SYST:ERR?") == '+0,"No error"'


def test_several_commands_in_one_message(rig):
    gen = _open(rig, "generator")
    assert gen.query("SOUR1:FREQ 50;:SOUR1:FREQ?;:OUTP1?") == "+5.000000000000000E+01;0"


@pytest.mark.parametrize(
    ("command", "error", "changed"),
    [
        # out of range: set to the nearest limit, -222 (33500B programming reference)
        ("SOUR1:FREQ 3.1e7", '-222,"Data out of range"', {"frequency_hz": 30e6}),
        ("SOUR1:FREQ 0", '-222,"Data out of range"', {"frequency_hz": 1e-6}),
        ("SOUR1:VOLT 20", '-222,"Data out of range"', {"amplitude_vpp": 10.0, "offset_v": 0.0}),
        ("SOUR1:VOLT nan", '-222,"Data out of range"', {}),
        ("SOUR1:FUNC WOBBLE", '-224,"Illegal parameter value"', {}),
        ("OUTP1 MAYBE", '-224,"Illegal parameter value"', {}),
        # past the ±5 V swing: the offset gives way, -221
        ("SOUR1:VOLT:OFFS 4.99", '-221,"Settings conflict', {"offset_v": 4.95}),
        ("SOUR1:BOGUS 1", '-113,"Undefined header"', {}),
        ("SOUR3:FREQ 1", '-114,"Header suffix out of range"', {}),
    ],
)
def test_raw_bad_setting_queues_scpi_error(rig, command, error, changed):
    gen = _open(rig, "generator")
    before = rig.lab.generator[1].as_dict()
    gen.write(command)
    assert gen.query("SYST:ERR?").startswith(error)
    assert gen.query("SYST:ERR?") == '+0,"No error"'
    after = rig.lab.generator[1].as_dict()
    assert {k: v for k, v in after.items()
            if (before[k] != v or k in changed) and k != "shape"} == \
        pytest.approx(changed)


def test_unknown_query_fails_within_timeout(rig):
    gen = _open(rig, "generator", timeout=150)
    t0, v0 = time.perf_counter(), rig.clock.time()
    with pytest.raises(VisaIOError, match="VI_ERROR_TMO"):
        gen.query("SOUR1:NOPE?")
    assert time.perf_counter() - t0 < 0.15
    assert rig.clock.time() - v0 == pytest.approx(0.15)     # the timeout is spent virtually
    assert gen.query("SYST:ERR?") == '-113,"Undefined header"'


def test_wall_timeouts_really_wait():
    with open_rig("empty", noise=False, timeouts="wall") as rig:
        gen = _open(rig, "generator", timeout=100)
        t0 = time.perf_counter()
        with pytest.raises(VisaIOError):
            gen.query("NOPE?")
        assert 0.09 < time.perf_counter() - t0 < 1.0


def test_unread_reply_is_discarded_with_query_interrupted(rig):
    gen = _open(rig, "generator")
    gen.write("*IDN?")                   # reply never read
    assert gen.query("OUTP1?") == "0"    # not the stale *IDN? reply
    assert gen.query("SYST:ERR?") == '-410,"Query INTERRUPTED"'


def test_rst_restores_defaults_and_lab(rig):
    gen = _open(rig, "generator")
    gen.write("SOUR1:FREQ 77;:SOUR1:VOLT 2;:OUTP1 ON")
    assert rig.lab.generator[1].output is True
    gen.write("*RST")
    assert float(gen.query("SOUR1:FREQ?")) == 1000.0
    assert float(gen.query("SOUR1:VOLT?")) == 0.1
    state = rig.lab.generator[1].as_dict()
    assert {k: state[k] for k in ("function", "frequency_hz", "amplitude_vpp", "offset_v",
                                  "output", "burst")} == {
        "function": "SIN", "frequency_hz": 1000.0, "amplitude_vpp": 0.1, "offset_v": 0.0,
        "output": False, "burst": None}


def test_cls_clears_error_queue(rig):
    gen = _open(rig, "generator")
    gen.write("NOPE")
    gen.write("*CLS")
    assert gen.query("SYST:ERR?") == '+0,"No error"'


def _record(daq, n=256):
    daq.write(f"ACQ:POIN {n}")
    daq.write("INIT")
    assert daq.query("*OPC?") == "1"


@pytest.mark.parametrize(("order", "big"), [("NORM", True), ("SWAP", False)])
def test_waveform_block_byte_order(rig, order, big):
    gen = _open(rig, "generator")
    gen.write("SOUR1:FREQ 400;:SOUR1:VOLT 1;:OUTP1 ON")
    daq = _open(rig, "acquisition")
    daq.write(f"FORM:BORD {order}")
    _record(daq, 256)
    both = daq.query_binary_values("FETC:WAV? CH5,CH1", datatype="f", is_big_endian=big,
                                   container=np.ndarray)
    assert both.shape == (512,)
    drive = daq.query_binary_values("FETC:WAV? CH5", datatype="f", is_big_endian=big,
                                    container=np.ndarray)
    np.testing.assert_array_equal(both[:256], drive)      # channel-major, one record
    t = np.arange(256) / 51200.0
    np.testing.assert_allclose(drive, 0.5 * np.sin(2 * np.pi * 400 * t), atol=1e-5)
    assert daq.query("SYST:ERR?") == '+0,"No error"'


def test_block_header_is_definite_length(rig):
    daq = _open(rig, "acquisition")
    _record(daq, 100)
    daq.write("FETC:WAV? CH1,CH2,CH3")
    raw = daq.read_raw()
    assert raw[:6] == b"#41200" and len(raw) == 6 + 1200 + 1 and raw.endswith(b"\n")


def test_fetch_without_record_and_bad_channel(rig):
    daq = _open(rig, "acquisition")
    with pytest.raises(VisaIOError):
        daq.query("FETC:WAV? CH1")
    assert daq.query("SYST:ERR?").startswith("-230")
    _record(daq)
    with pytest.raises(VisaIOError):
        daq.query("FETC:WAV? CH9")
    assert daq.query("SYST:ERR?") == '-224,"Illegal parameter value"'


def test_acquisition_settings_reach_the_lab(rig):
    daq = _open(rig, "acquisition")
    daq.write("ACQ:SRAT 10240;:ACQ:POIN 512;:INP2:RANG 0.3")
    t0 = rig.clock.time()
    _record(daq, 512)
    assert rig.clock.time() - t0 == pytest.approx(512 / 10240)   # the record took its time
    assert daq.query("STAT:OVLD?") == "0,0,0,0,0,0"


def test_overload_flagged(rig):
    gen = _open(rig, "generator")
    gen.write("SOUR1:FREQ 100;:SOUR1:VOLT 1;:OUTP1 ON")    # drive monitor 0.5 V peak
    daq = _open(rig, "acquisition")
    daq.write("INP5:RANG 0.3")
    _record(daq)
    assert daq.query("STAT:OVLD?") == "0,0,0,0,1,0"


def test_output_off_trigger_waits_for_generator(rig):
    gen = _open(rig, "generator")
    daq = _open(rig, "acquisition", timeout=100)
    gen.write("SOUR2:FREQ 3014;:SOUR2:VOLT 1;:OUTP2 ON")
    daq.write("TRIG:SOUR OOFF;:ACQ:POIN 512;:INIT")
    with pytest.raises(VisaIOError):
        daq.query("*OPC?")                   # armed, not yet triggered
    gen.write("OUTP2 OFF")
    assert daq.query("*OPC?") == "1"
    bar = daq.query_binary_values("FETC:WAV? CH4", container=np.ndarray, is_big_endian=True)
    assert np.max(np.abs(bar)) > 0


def test_lock_per_resource_threads(rig):
    """Threads with their own sessions on one instrument get their own replies."""
    gen = _open(rig, "generator")
    gen.write("SOUR1:FREQ 111;:SOUR2:FREQ 222")
    bad = []

    def worker(ch, expected):
        r = _open(rig, "generator")
        for _ in range(100):
            if float(r.query(f"SOUR{ch}:FREQ?")) != expected:
                bad.append(ch)

    ts = [threading.Thread(target=worker, args=(c, e)) for c, e in ((1, 111.0), (2, 222.0))]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert bad == []


def test_rigs_are_independent():
    with open_rig("empty", noise=False) as a, open_rig("empty", noise=False) as b:
        ga, gb = _open(a, "generator"), _open(b, "generator")
        ga.write("SOUR1:FREQ 10")
        assert float(gb.query("SOUR1:FREQ?")) == 1000.0
        assert a.library is not b.library
        assert a.resource_manager is not b.resource_manager


def test_registered_handlers_str_and_bytes(rig):
    sim = rig.instrument("acquisition")
    sim.register(r"LAB:TEMP\?", lambda s, m: "21.5")
    sim.register(rb"raw\x01", lambda s, m: b"\x00\x0a\xff")
    sim.register(r"SYST:ERR\?", lambda s, m: FALLTHROUGH)
    daq = _open(rig, "acquisition")
    assert daq.query("lab:temp?") == "21.5"            # matched case-insensitively
    daq.write_raw(b"raw\x01\n")
    assert daq.read_bytes(4) == b"\x00\x0a\xff\n"       # whole reply, termination after
    assert daq.query("SYST:ERR?") == '+0,"No error"'    # FALLTHROUGH: the table answers
    with pytest.raises(ValueError, match="`pattern`"):
        sim.register(3, lambda s, m: None)


def test_generator_trigger_locks_the_phase(rig):
    gen = _open(rig, "generator")
    gen.write("SOUR1:FREQ 437;:SOUR1:VOLT 1;:OUTP1 ON")
    daq = _open(rig, "acquisition")
    daq.write("FORM:BORD SWAP;:ACQ:POIN 500")
    t = np.arange(500) / 51200.0

    def phase(trigger):
        daq.write(f"TRIG:SOUR {trigger}")
        _record(daq, 500)
        x = daq.query_binary_values("FETC:WAV? CH5", container=np.ndarray)
        # v = 0.5 sin(ω(t0 + t)): the fitted phase at t = 0 is ω t0 mod 2π
        w = 2 * np.pi * 437
        c, *_ = np.linalg.lstsq(np.column_stack([np.sin(w * t), np.cos(w * t)]), x, rcond=None)
        return np.angle(c[0] + 1j * c[1])

    synced = [phase("GEN") for _ in range(3)]
    free = [phase("IMM") for _ in range(3)]
    np.testing.assert_allclose(synced, 0.0, atol=1e-3)      # every record starts on the sync
    assert np.ptp(free) > 0.1                               # free-running records do not
