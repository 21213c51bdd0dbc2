"""open_rig end to end: the drivers on the virtual rig measure the paper's physics.

Expected numbers are derived here independently of the serving layer and the lab code: the
cup mass from its geometry, the liquid mass as ρπa²L from the liquid table, the bar's f₀ and
Q₀ from the paper (3014 Hz, 1004), the λ/4 frequency as V/4L. Phasors come from
``analysis.phasors.demodulate`` (x(t) = Re[X e^(-iωt)], TEAM.md convention); the bar's mode
from ``analysis.resonances`` and, as a cross-check, a local single-pole least-squares fit.
"""

import numpy as np
import pytest
from pyvisa.errors import InvalidSession
from scipy.optimize import least_squares

from analysis.phasors import demodulate
from analysis.resonances import find_resonances, half_power
from instruments import Acquisition, SignalGenerator
from simulators import SCENES, open_rig


def demod(t, x, f):
    """Phasor X of x(t) = Re[X e^(-iωt)] + c (analysis.phasors, least squares)."""
    return complex(demodulate(t, x, f))


class Bench:
    """The drivers on a rig, as a procedure would hold them."""

    def __init__(self, rig):
        self.rig = rig
        self.gen = SignalGenerator(rig.resource_manager, rig.addresses["generator"])
        self.daq = Acquisition(rig.resource_manager, rig.addresses["acquisition"])
        self.daq.sample_rate = 51200.0
        self.daq.record_length = 8192

    def mass(self, f, amplitude=1.0):
        """F/a_A, F/a_B and F/mean(a) at `f` (kg)."""
        self.gen.channel(1).configure(frequency=f, amplitude=amplitude, output=True)
        rec = self.daq.acquire(["force", "accel_a", "accel_b"])
        F, A, B = (demod(rec.t, rec.data[k], f) for k in ("force", "accel_a", "accel_b"))
        assert not rec.any_overload
        return F / A, F / B, 2 * F / (A + B)

    def close(self):
        self.gen.check_errors()
        self.daq.check_errors()
        self.gen.close()
        self.daq.close()


def _cup_mass(cup):
    """M_c from the cup's geometry: ρ π (R² h − a² d) + hardware."""
    return cup.density * np.pi * (cup.outer_radius**2 * cup.height
                                  - cup.cavity_radius**2 * cup.cavity_depth) + cup.hardware_mass


@pytest.fixture
def empty():
    with open_rig("empty", seed=0) as rig:
        bench = Bench(rig)
        yield bench
        bench.close()


def test_open_rig_interface():
    with open_rig("empty", seed=0, noise=False) as rig:
        assert set(rig.addresses) == {"generator", "scope", "acquisition", "dmm_humidity",
                                      "dmm_temperature"}
        assert rig.clock is rig.lab.clock
        t0 = rig.clock.time()
        rig.clock.sleep(2.5)
        assert rig.clock.time() == t0 + 2.5
        res = rig.resource_manager.open_resource(rig.addresses["generator"])
    with pytest.raises(InvalidSession):
        res.query("*IDN?")            # closed with the rig
    rig.close()                       # idempotent
    assert "empty" in SCENES and "granular" in SCENES


def test_unknown_scene():
    with pytest.raises(ValueError, match="`scene` must be one of"):
        open_rig("sand-castle")


def test_seeded_records_reproduce():
    out = []
    for _ in range(2):
        with open_rig("empty", seed=5) as rig:
            b = Bench(rig)
            b.gen.channel(1).configure(frequency=100.0, amplitude=1.0, output=True)
            out.append(b.daq.acquire(["force"]).data["force"])
            b.close()
    np.testing.assert_array_equal(out[0], out[1])


def test_empty_cup_mass_at_100_hz(empty):
    _, _, m = empty.mass(100.0)
    m_c = _cup_mass(empty.rig.lab.cup)
    assert m == pytest.approx(m_c, rel=5e-5)  # measured 5e-6
    assert abs(m.imag) / m_c < 5e-5


def test_liquid_adds_its_mass():
    from analysis.liquids import WATER

    with open_rig("liquid", seed=1, liquid="water") as rig:
        bench = Bench(rig)
        _, _, m = bench.mass(100.0)
        cup = rig.lab.cup
        liquid = WATER.density * np.pi * cup.cavity_radius**2 * cup.cavity_depth  # full cavity
        expected = _cup_mass(cup) + liquid
        assert m == pytest.approx(expected, rel=6e-5)  # measured 6e-6
        assert m.real - _cup_mass(cup) == pytest.approx(liquid, rel=6e-4)  # 6e-5
        bench.close()


def test_wobble_seen_by_each_accelerometer_not_their_mean(empty):
    m_c = _cup_mass(empty.rig.lab.cup)
    freqs = np.arange(4000.0, 8001.0, 125.0)
    dev_a, dev_b, dev_mean = [], [], []
    for f in freqs:
        a, b, mean = empty.mass(f)
        dev_a.append(abs(a) / m_c - 1)
        dev_b.append(abs(b) / m_c - 1)
        dev_mean.append(abs(mean) / m_c - 1)
    dev_a, dev_b, dev_mean = map(np.asarray, (dev_a, dev_b, dev_mean))
    # each alone: a swing of several per cent, of opposite sign, centred near 6 kHz
    assert np.max(np.abs(dev_a)) > 0.05 and np.max(np.abs(dev_b)) > 0.05
    assert 5500 <= freqs[np.argmax(np.abs(dev_a))] <= 6500
    assert 5500 <= freqs[np.argmax(np.abs(dev_b))] <= 6500
    below = freqs < 5900
    assert np.all(np.sign(dev_a[below]) == -np.sign(dev_b[below]))
    # the mean cancels it
    assert np.max(np.abs(dev_mean)) < 0.005


def test_fluorocarbon_quarter_wave_near_6_khz():
    from analysis.liquids import FLUOROCARBON, FLUOROCARBON_FILL

    f_q = FLUOROCARBON.sound_speed / (4 * FLUOROCARBON_FILL)    # Model I: kL = π/2
    with open_rig("liquid", seed=2, liquid="fluorocarbon") as rig:
        bench = Bench(rig)
        m_c = _cup_mass(rig.lab.cup)
        freqs = np.arange(5400.0, 6601.0, 20.0)
        m2 = np.array([(bench.mass(f, amplitude=0.2)[2] - m_c).imag for f in freqs])
        bench.close()
    assert freqs[np.argmax(m2)] == pytest.approx(f_q, rel=0.01)          # M₂ peaks at λ/4
    assert np.all(m2 > -1e-4)                                     # passive: ωM₂ ≥ 0


def _fit_single_mode(f, h):
    """Least-squares fit of h(f) = c/(f₀² − f² − i f f₀/Q) + d (complex c, d)."""
    i = np.argmax(np.abs(h))
    c0 = h[i] * (-1j * f[i] ** 2 / 1000.0)

    def res(p):
        f0, q, cr, ci, dr, di = p
        r = (cr + 1j * ci) / (f0**2 - f**2 - 1j * f * f0 / q) + (dr + 1j * di) - h
        return np.concatenate([r.real, r.imag])

    p = least_squares(res, [f[i], 1000.0, c0.real, c0.imag, 0.0, 0.0], x_scale="jac").x
    return p[0], p[1]


def test_empty_bar_scan_peaks_at_3014_hz_q_1004(empty):
    gen, daq = empty.gen, empty.daq
    gen.channel(1).output = False
    gen.channel(2).configure(frequency=3004.0, amplitude=1.0, output=True)
    freqs = np.arange(3004.0, 3024.01, 0.5)                      # the paper's 0.5 Hz steps
    h = []
    for f in freqs:
        gen.channel(2).frequency = f
        rec = daq.acquire(["accel_bar", "drive_bar"])
        h.append(demod(rec.t, rec.data["accel_bar"], f) / demod(rec.t, rec.data["drive_bar"], f))
    h = np.asarray(h)
    assert abs(freqs[np.argmax(np.abs(h))] - 3014.0) <= 0.5
    f0, q = _fit_single_mode(freqs, h)
    # tolerances ~10x the errors measured (in brackets): a shift of a tenth of a line width
    # (0.3 Hz, 1e-4) fails every one of them
    assert f0 == pytest.approx(3014.0, rel=1.5e-6)          # (1.2e-7)
    assert q == pytest.approx(1004.0, rel=1e-5)             # (8e-7)
    (res,) = find_resonances(freqs, h)                    # continuation + Muller + refinement
    assert res.f_hz == pytest.approx(3014.0, rel=5e-9)      # (5e-10)
    assert res.q == pytest.approx(1004.0, rel=2e-5)         # (1.9e-6)
    hp = half_power(freqs, h)
    assert hp.f_hz == pytest.approx(3014.0, rel=2e-6)       # (1.8e-7)
    assert hp.q == pytest.approx(1004.0, rel=5e-5)          # (4.1e-6), on 0.5 Hz steps


def test_empty_bar_ringdown_alpha(empty):
    gen, daq = empty.gen, empty.daq
    gen.channel(2).configure(frequency=3014.0, amplitude=1.0, output=True)
    daq.record_length = 25600                                   # 0.5 s
    daq.trigger_source = "OUTPUT_OFF"
    daq.arm()
    gen.channel(2).output = False
    rec = daq.fetch(["accel_bar"])
    x = rec.data["accel_bar"]
    # envelope by demodulating successive 20 ms windows at f0
    win = 1024
    t_mid, amp = [], []
    for k in range(0, x.size - win + 1, win):
        sl = slice(k, k + win)
        amp.append(abs(demod(rec.t[sl], x[sl], 3014.0)))
        t_mid.append(rec.t[sl].mean())
    slope = np.polyfit(t_mid, np.log(amp), 1)[0]
    alpha0 = np.pi * 3014.0 / 1004.0                              # ≈ 9.43 neper/s
    assert -slope == pytest.approx(alpha0, rel=1e-4)  # measured 9e-6


@pytest.mark.parametrize("scene", ["granular", "viscous"])
def test_measured_mass_is_the_media_effective_mass(scene):
    """F/mean(a) − M_c through the drivers equals the medium's own M̃(ω) (Eq. `def`)."""
    with open_rig(scene, seed=4) as rig:
        bench = Bench(rig)
        m_c = _cup_mass(rig.lab.cup)
        for f in (500.0, 2500.0):
            m = bench.mass(f, amplitude=0.5)[2] - m_c
            expected = complex(rig.lab.medium.effective_mass(2 * np.pi * f))
            assert m == pytest.approx(expected, rel=3e-4)  # measured 2.7e-5
        bench.close()
