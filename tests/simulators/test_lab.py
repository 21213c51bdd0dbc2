"""The lab model through Lab.acquire + analysis.phasors.demodulate (issue 3 acceptance)."""


import numpy as np
import pytest

from analysis.phasors import demodulate
from simulators.clock import VirtualClock
from simulators.lab import Lab
from simulators.media import EmptyMedium, LiquidMedium
from simulators.scenes import make_lab

FS = 51200.0
N = 8192
S_FORCE = 11.24e-3  # V/N, the gauge's data sheet
S_ACC = 10.2e-3  # V/(m/s²)

# The default cup, from its drawing: Al body Ø45 × 42 mm with the Ø25.4 × 30.7 mm cavity, plus
# 12 g of accelerometers and gauge top.
M_C = 2700 * np.pi * (0.0225**2 * 0.042 - 0.0127**2 * 0.0307) + 0.012


def drive(lab, f_hz, vpp=1.0, channel=1):
    g = lab.generator[channel]
    g.frequency_hz = f_hz
    g.amplitude_vpp = vpp
    g.output = True


def cup_phasors(lab, f_hz, n=N, fs=FS, ranges=None):
    """F (N), a_A, a_B (m/s²) phasors of one record at f_hz."""
    t0 = lab.clock.time()
    volts, overload = lab.acquire(["force", "accel_a", "accel_b"], fs, n,
                                  ranges or {"force": 1.0, "accel_a": 2.0, "accel_b": 2.0})
    assert not any(overload.values())
    t = t0 + np.arange(n) / fs
    F = demodulate(t, volts["force"].astype(float) / S_FORCE, f_hz)
    a = demodulate(t, volts["accel_a"].astype(float) / S_ACC, f_hz)
    b = demodulate(t, volts["accel_b"].astype(float) / S_ACC, f_hz)
    return F, a, b


@pytest.fixture(scope="module")
def empty_lab():
    return make_lab("empty", seed=3)


def test_empty_cup_mass_at_100_hz(empty_lab):
    drive(empty_lab, 100.0)
    F, a, b = cup_phasors(empty_lab, 100.0)
    m = F / ((a + b) / 2)
    assert abs(m.real / M_C - 1) < 5e-3
    assert abs(m.imag) < 5e-3 * M_C
    assert 0.10 < M_C < 0.20  # a realistic 0.1–0.2 kg aluminium cup


def test_liquid_adds_its_mass_at_100_hz():
    lab = make_lab("liquid", seed=1, liquid="water", fill_height=0.025)
    drive(lab, 100.0)
    F, a, b = cup_phasors(lab, 100.0)
    m_liquid = 998.0 * np.pi * 0.0127**2 * 0.025  # ρ_water π a² L
    m = (F / ((a + b) / 2)).real
    assert abs(m / (M_C + m_liquid) - 1) < 5e-3
    # the liquid is resolved, not lost in the tolerance: ≈ 12.6 g on ≈ 150 g
    assert m - M_C == pytest.approx(m_liquid, rel=0.01)  # measured 9e-4


def test_wobble_seen_by_each_accelerometer_cancelled_by_mean(empty_lab):
    freqs = np.arange(4000.0, 8001.0, 100.0)
    dev_a, dev_b, dev_mean = [], [], []
    for f in freqs:
        drive(empty_lab, f)
        F, a, b = cup_phasors(empty_lab, f, n=4096)
        dev_a.append(abs(F / a / M_C - 1))
        dev_b.append(abs(F / b / M_C - 1))
        dev_mean.append(abs(F / ((a + b) / 2) / M_C - 1))
    dev_a, dev_b, dev_mean = map(np.asarray, (dev_a, dev_b, dev_mean))
    for dev in (dev_a, dev_b):
        assert dev.max() > 0.05  # a visible resonance structure in either accelerometer
        assert 5500 <= freqs[np.argmax(dev)] <= 6500  # near 6 kHz
        assert dev[0] < dev.max() / 3 and dev[-1] < dev.max() / 3
    assert dev_mean.max() < 5e-3  # the mean is the cup's axial acceleration


def test_fluorocarbon_quarter_wave_resonance_where_model_one_puts_it():
    medium = LiquidMedium("fluorocarbon")
    f_q = medium.sound_speed / (4 * medium.fill_height)  # qL = π/2 for the lossless liquid
    assert 4500 < f_q < 7500  # near 6 kHz (Fig. fluorinert)
    lab = Lab(seed=2, medium=medium)
    freqs = np.arange(0.8 * f_q, 1.2 * f_q, 0.005 * f_q)
    mags = []
    for f in freqs:
        drive(lab, f, vpp=0.2)
        F, a, b = cup_phasors(lab, f, n=4096, ranges={"force": 10.0, "accel_a": 10.0,
                                                      "accel_b": 10.0})
        mags.append(abs(F / ((a + b) / 2) - M_C))
    f_peak = freqs[np.argmax(mags)]
    assert f_peak == pytest.approx(f_q, rel=0.01)
    assert max(mags) > 3 * medium.static_mass


def test_same_seed_identical_records_other_seed_differs():
    recs = []
    for seed in (7, 7, 8):
        lab = make_lab("empty", seed=seed)
        drive(lab, 250.0)
        recs.append(lab.acquire(None, FS, 2048, 1.0)[0])
    for name in recs[0]:
        assert np.array_equal(recs[0][name], recs[1][name])
        assert not np.array_equal(recs[0][name], recs[2][name])


def test_resumed_run_equals_uninterrupted():
    def point(lab, f):
        drive(lab, f)
        return [lab.acquire(None, FS, 1024, 1.0)[0] for _ in range(2)]

    lab = make_lab("empty", seed=5)
    run = {f: point(lab, f) for f in (100.0, 200.0, 300.0)}
    t_resume = 2 * 2 * 1024 / FS  # the clock when the interrupted run reached 300 Hz
    lab2 = Lab(seed=5, medium=EmptyMedium(), clock=VirtualClock(t_resume))
    resumed = point(lab2, 300.0)
    for r1, r2 in zip(run[300.0], resumed, strict=True):
        for name in r1:
            assert np.array_equal(r1[name], r2[name])
    # a second record at one setting has fresh noise
    n1 = run[300.0][0]["drive"].astype(float)
    n2 = run[300.0][1]["drive"].astype(float)
    assert not np.array_equal(n1, n2)


def test_noise_level_and_independence_of_the_clock():
    rec = []
    for start in (0.0, 12.345):
        lab = Lab(seed=9, clock=VirtualClock(start))
        lab.generator[1].frequency_hz = 440.0  # output off: the record is noise only
        rec.append(lab.acquire(["force", "accel_a"], FS, 8192, 1.0)[0])
    assert np.array_equal(rec[0]["force"], rec[1]["force"])
    # gauge 0.2 mN rms × 11.24 mV/N beside the digitiser's 2 µV rms on a 1 V range
    expected = np.hypot(0.2e-3 * S_FORCE, 2e-6 * 1.0)
    assert abs(np.std(rec[0]["force"]) / expected - 1) < 0.05
    # accelerometer 0.5 mm/s² rms × 10.2 mV/(m/s²)
    expected = np.hypot(0.5e-3 * S_ACC, 2e-6 * 1.0)
    assert abs(np.std(rec[0]["accel_a"]) / expected - 1) < 0.05
    assert abs(np.corrcoef(rec[0]["force"], rec[0]["accel_a"])[0, 1]) < 0.05


def test_overload_flagged_and_clipped(empty_lab):
    drive(empty_lab, 100.0, vpp=1.0)
    volts, overload = empty_lab.acquire(["force", "drive"], FS, 1024, {"force": 0.01,
                                                                        "drive": 10.0})
    assert overload["force"] and not overload["drive"]
    assert np.max(np.abs(volts["force"])) <= 0.01
    assert np.isclose(np.max(volts["force"]), 0.01, rtol=1e-4)


def test_24_bit_quantisation_and_clock(empty_lab):
    drive(empty_lab, 1000.0)
    t0 = empty_lab.clock.time()
    volts, _ = empty_lab.acquire(["accel_a"], FS, 1000, 2.0)
    assert np.isclose(empty_lab.clock.time() - t0, 1000 / FS, rtol=0, atol=1e-12)
    lsb = 4.0 / 2**24
    codes = volts["accel_a"].astype(float) / lsb
    assert np.allclose(codes, np.round(codes), atol=1e-3)


def test_drive_monitor_and_phase(empty_lab):
    drive(empty_lab, 500.0, vpp=2.0)
    empty_lab.generator[1].offset_v = 0.25
    t0 = empty_lab.clock.time()
    volts, _ = empty_lab.acquire(["drive"], FS, 4096, 2.0)
    t = t0 + np.arange(4096) / FS
    v = volts["drive"].astype(float)
    expected = 0.25 + 1.0 * np.sin(2 * np.pi * 500.0 * t)  # SIN, 2 Vpp, 0.25 V offset
    assert np.max(np.abs(v - expected)) < 1e-3
    empty_lab.generator[1].offset_v = 0.0


def test_output_off_reads_noise_only(empty_lab):
    drive(empty_lab, 100.0)
    empty_lab.generator[1].output = False
    volts, _ = empty_lab.acquire(["force", "accel_a"], FS, 4096, 1.0)
    assert np.std(volts["force"]) < 1e-4
    empty_lab.generator[1].output = True


def test_describe(empty_lab):
    d = empty_lab.describe()
    assert np.isclose(d["cup"]["mass_kg"], M_C)
    assert d["medium"]["name"] == "empty" and d["sensors"]["force"]["sensitivity"] == S_FORCE


def test_tone_above_nyquist_is_filtered(empty_lab):
    drive(empty_lab, 30000.0)
    volts, _ = empty_lab.acquire(["force", "drive"], FS, 2048, 1.0)  # Nyquist 25.6 kHz
    assert np.std(volts["force"]) < 1e-4 and np.std(volts["drive"]) < 1e-4
    drive(empty_lab, 20000.0)
    volts, _ = empty_lab.acquire(["drive"], FS, 2048, 1.0)
    assert np.isclose(np.std(volts["drive"]), 0.5 / np.sqrt(2), rtol=0.01)


def test_bad_input_raises(empty_lab):
    with pytest.raises(ValueError, match="channels"):
        empty_lab.acquire(["nope"], FS, 100)
    with pytest.raises(ValueError, match="sample_rate"):
        empty_lab.acquire(["force"], -1.0, 100)
    with pytest.raises(ValueError, match="n_samples"):
        empty_lab.acquire(["force"], FS, 0)
    with pytest.raises(ValueError, match="ranges"):
        empty_lab.acquire(["force"], FS, 10, {"force": 0.0})
    with pytest.raises(ValueError, match="frequency_hz"):
        empty_lab.generator[1].frequency_hz = -5
    with pytest.raises(ValueError, match="function"):
        empty_lab.generator[1].function = "TRIANGLE"
    with pytest.raises(ValueError, match="number"):
        empty_lab.generator[3]
    with pytest.raises(ValueError, match="medium"):
        empty_lab.set_medium(object())
    with pytest.raises(ValueError, match="scene"):
        make_lab("plasma")
    with pytest.raises(ValueError, match="seed"):
        Lab(seed=-1)


