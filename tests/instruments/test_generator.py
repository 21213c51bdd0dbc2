"""SignalGenerator: command/response pairs per setting, validators, swing limit, burst.

The expected strings are the 33500B-style SCPI of the driver and the reply format of the
simulated instrument's YAML (``{:+.16E}`` floats, ``0``/``1`` booleans).
"""

import pytest

from instruments import InstrumentError, SignalGenerator


def _sci(x):
    """The 33500B's real reply: 16 significant digits."""
    return f"{x:+.15E}"


@pytest.mark.parametrize(
    ("name", "value", "command", "reply"),
    [
        ("function", "SIN", "SOUR{n}:FUNC SIN", "SIN"),
        ("frequency", 1234.5, "SOUR{n}:FREQ 1234.5", _sci(1234.5)),
        ("frequency", 1e-6, "SOUR{n}:FREQ 1e-06", _sci(1e-6)),      # range ends
        ("frequency", 30e6, "SOUR{n}:FREQ 30000000.0", _sci(30e6)),   # a 33522B's sine
        ("function", "SQUARE", "SOUR{n}:FUNC SQU", "SQU"),
        ("amplitude", 0.25, "SOUR{n}:VOLT 0.25", _sci(0.25)),
        ("amplitude", 1e-3, "SOUR{n}:VOLT 0.001", _sci(1e-3)),
        ("amplitude", 10.0, "SOUR{n}:VOLT 10.0", _sci(10.0)),
        ("offset", -0.5, "SOUR{n}:VOLT:OFFS -0.5", _sci(-0.5)),
        ("output", True, "OUTP{n} 1", "1"),
        ("output", False, "OUTP{n} 0", "0"),
        ("burst_enabled", True, "SOUR{n}:BURS:STAT 1", "1"),
        ("burst_mode", "GATED", "SOUR{n}:BURS:MODE GAT", "GAT"),
        ("burst_cycles", 50, "SOUR{n}:BURS:NCYC 50", _sci(50)),
        ("trigger_source", "BUS", "TRIG{n}:SOUR BUS", "BUS"),
    ],
)
@pytest.mark.parametrize("n", [1, 2])
def test_setting_protocol(gen, gen_log, n, name, value, command, reply):
    ch = gen.channel(n)
    ch.snapshot()  # the swing check then knows amplitude and offset without asking
    gen_log.mark()
    setattr(ch, name, value)
    assert gen_log() == [(command.format(n=n), None)]
    gen_log.mark()
    assert getattr(ch, name) == value
    query = ch.settings()[name].get_cmd.format(ch=n)
    assert gen_log() == [(query, reply)]
    gen.check_errors()


def test_identity_and_common_commands(gen, gen_log):
    assert gen.idn.startswith("Keysight Technologies,33522B,")
    gen.wait()
    gen.trigger()
    gen.clear_status()
    assert [c for c, _ in gen_log()] == ["*IDN?", "*OPC?", "*TRG", "*CLS"]


@pytest.mark.parametrize(
    ("name", "value", "match"),
    [
        ("frequency", 0.0, r"`frequency` = 0 Hz is out of range.*\[1e-06, 3e\+07\] Hz"),
        ("frequency", 3.1e7, r"`frequency` = 3\.1e\+07 Hz is out of range"),
        ("frequency", float("nan"), "`frequency` must be finite"),
        ("frequency", "1 kHz", "`frequency` must be a number"),
        ("amplitude", 5e-4, r"`amplitude` = 0\.0005 Vpp is out of range.*\[0\.001, 10\] Vpp"),
        ("amplitude", 10.5, r"`amplitude` = 10\.5 Vpp is out of range"),
        ("offset", 5.5, r"`offset` = 5\.5 V is out of range"),
        ("function", "SQU", r"`function` = 'SQU' is not allowed: choose one of 'SIN'"),
        ("output", "yes", "`output` must be True or False"),
        ("burst_cycles", 2.5, "`burst_cycles` must be an integer"),
        ("burst_cycles", 0, r"`burst_cycles` = 0 is out of range"),
        ("trigger_source", "SOFTWARE", "`trigger_source` = 'SOFTWARE' is not allowed"),
    ],
)
def test_out_of_range_raises_before_io(gen, gen_log, name, value, match):
    gen_log.mark()
    with pytest.raises(ValueError, match=match):
        setattr(gen.channel(1), name, value)
    assert gen_log() == []


def test_swing_limit_spans_amplitude_and_offset(gen, gen_log):
    ch = gen.channel(1)
    ch.amplitude = 8.0          # 4 V peak
    ch.offset = 1.0             # 1 + 4 = 5 V: allowed (the limit itself)
    gen_log.mark()
    with pytest.raises(ValueError, match=r"\|offset\| \+ amplitude/2 = 5\.5 V must be <= 5 V"):
        ch.offset = 1.5
    with pytest.raises(ValueError, match="exceeds the output swing"):
        ch.amplitude = 9.0
    assert gen_log() == []      # both rejected from the cached values, no I/O
    assert (ch.amplitude, ch.offset) == (8.0, 1.0)


def test_swing_limit_queries_unknown_value(rig, gen, gen_log):
    gen.channel(2).offset = 4.0
    other = SignalGenerator(rig.resource_manager, rig.addresses["generator"], timeout_ms=500)
    try:
        gen_log.mark()
        with pytest.raises(ValueError, match="exceeds the output swing"):
            other.channel(2).amplitude = 2.5     # 4 + 1.25 > 5: it must ask for the offset
        assert gen_log() == [("SOUR2:VOLT:OFFS?", _sci(4.0))]
    finally:
        other.close()


def test_configure_orders_writes_to_stay_within_swing(gen, gen_log):
    ch = gen.channel(1)
    ch.configure(amplitude=9.0, offset=0.0)
    gen_log.mark()
    # shrink the amplitude before raising the offset: 9 Vpp with 3 V would be 7.5 V
    ch.configure(frequency=50.0, amplitude=2.0, offset=3.0, output=True)
    assert [c for c, _ in gen_log()] == ["SOUR1:FREQ 50.0", "SOUR1:VOLT 2.0",
                                         "SOUR1:VOLT:OFFS 3.0", "OUTP1 1"]
    gen_log.mark()
    # grow the amplitude after lowering the offset
    ch.configure(amplitude=8.0, offset=0.5)
    assert [c for c, _ in gen_log()] == ["SOUR1:VOLT:OFFS 0.5", "SOUR1:VOLT 8.0"]
    gen.check_errors()
    with pytest.raises(ValueError, match="exceeds the output swing"):
        ch.configure(amplitude=10.0, offset=0.5)


def test_configure_burst(gen, gen_log):
    gen_log.mark()
    gen.channel(2).configure_burst(20, mode="TRIGGERED", trigger="BUS")
    assert [c for c, _ in gen_log()] == ["SOUR2:BURS:NCYC 20", "SOUR2:BURS:MODE TRIG",
                                         "TRIG2:SOUR BUS", "SOUR2:BURS:STAT 1"]
    gen_log.mark()
    with pytest.raises(ValueError, match="`burst_cycles`"):
        gen.channel(2).configure_burst(0)
    assert gen_log() == []


def test_channel_numbering(gen):
    assert gen.channels[0] is gen.channel(1) and gen.channels[1] is gen.channel(2)
    assert gen.channel(SignalGenerator.BAR).number == 2
    with pytest.raises(ValueError, match="`number` = 3 is not allowed"):
        gen.channel(3)


def test_reset_restores_defaults(gen):
    ch = gen.channel(1)
    ch.configure(frequency=77.0, amplitude=2.0, output=True)
    gen.reset()
    assert (ch.frequency, ch.amplitude, ch.offset, ch.output) == (1000.0, 0.1, 0.0, False)


def test_check_errors_reports_instrument_messages(gen):
    gen.write("SOUR1:FREQ 3.1e7")     # raw: the driver's validator is bypassed
    gen.write("SOUR1:BOGUS 1")
    with pytest.raises(InstrumentError) as info:
        gen.check_errors()
    assert info.value.errors == [(-222, "Data out of range"), (-113, "Undefined header")]
    assert "-222" in str(info.value) and "generator" in str(info.value)
    gen.check_errors()                # the queue is empty now


def test_snapshot_holds_identity_and_every_setting(gen):
    gen.channel(2).frequency = 3014.0
    snap = gen.snapshot()
    assert snap["idn"].startswith("Keysight")
    assert snap["address"] == gen.address
    for n in ("1", "2"):
        assert set(snap["channels"][n]["settings"]) == set(gen.channel(1).settings())
    assert snap["channels"]["2"]["settings"]["frequency"] == 3014.0
    assert snap["channels"]["1"]["units"]["frequency"] == "Hz"
