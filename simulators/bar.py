"""The virtual flex bar: the paper's Timoshenko cavity bar driven by piezo benders.

The bar is :class:`analysis.beams.CavityBar` (Appendix A, Eq. `tim` with the hinge law Eq. `bm`
and the point mass M̃(ω) − M_h of Eq. `density2`), stainless steel 20.32 × 3.81 × 3.18 cm with
the cup's cavity (Ø 2.54 cm, 3.07 cm deep), flexing across its 3.18 cm thickness. Its hinge is
calibrated so that the empty fundamental is f₀ = 3014 Hz and its structural loss factor so that
Q₀ = 1004 (§`sec:resbar`). Two pairs of piezo disks near the ends act as a symmetric pair of
bending moments, M = κ_p V per volt on generator channel 2; the accelerometer under the cavity
reads a = −ω² u(0). The forced response is the boundary-value problem solved exactly at each
frequency by ``CavityBar.drive_response``.

Ring-downs are the linear system's response to the drive switched off from steady state:
x_rd(τ) = x_ss(τ) − x_on(τ), where x_on is the (causal) response to the same sinusoid switched
*on* at τ = 0. x_on is the inverse Fourier–Laplace transform of T(ω) S_on(ω) along the line
Im ω = c > 0 (no poles there: the system is causal), sampled on the grid ω_k = 2πk/P + ic; by
Poisson summation the discrete sum is exactly the periodised, damped x_on, so the only errors are
the wrap-around e^(−c(P−τ)) (≈ 1e-8 here) and the band limit at the Nyquist frequency (the
digitiser's anti-alias filter). No modal or exponential form is assumed.
"""

import functools

import numpy as np
import scipy.fft

from analysis import paper
from analysis.beams import Bar, CavityBar, loss_factor_for_q
from simulators.media import CAVITY_DEPTH, CAVITY_RADIUS, EmptyMedium

__all__ = ["VirtualBar", "paper_cavity_bar", "ringdown_response", "BAR_GEOMETRY"]

#: The paper's bar (§`sec:resbar`): `analysis.paper.BAR`.
BAR_GEOMETRY = paper.BAR
#: Decay exponent c·(P − T_rec) of the contour shift: wrap-around error e^(−18) ≈ 1.5e-8,
#: round-off amplified by at most e^(18/4) ≈ 90 at the end of the record.
_RINGDOWN_SHIFT = 18.0
#: Length of the periodic grid relative to the record.
_RINGDOWN_PERIOD = 5
#: Frequencies per batched boundary-value solve.
_CHUNK = 8192


def ringdown_response(transfer, omega_d, drive, sample_rate, n_samples, grid=None):
    """Response after a steady sinusoidal drive is switched off at τ = 0.

    Parameters
    ----------
    transfer : callable
        T(ω): response per unit drive, for complex ω arrays (analytic in the upper half plane).
    omega_d : float
        Drive angular frequency (rad/s).
    drive : complex
        Drive phasor D: the drive was Re[D e^(−iω_d τ)] for τ < 0 and is 0 after.
    sample_rate : float
        Samples per second.
    n_samples : int
        Record length; the record samples τ = 0, 1/fs, ….
    grid : dict, optional
        A cache for T on the contour grid (keyed by sample rate and grid size).

    Returns
    -------
    ndarray of float64
        x(τ_n), n = 0 … n_samples − 1.
    """
    n = int(n_samples)
    fs = float(sample_rate)
    t_rec = n / fs
    N = scipy.fft.next_fast_len(_RINGDOWN_PERIOD * n)
    P = N / fs
    c = _RINGDOWN_SHIFT / (P - t_rec)
    key = (fs, N)
    Tk = None if grid is None else grid.get(key)
    if Tk is None:
        w = 2 * np.pi * np.arange(N // 2 + 1) / P + 1j * c
        Tk = np.asarray(transfer(w), complex)
        if grid is not None:
            grid[key] = Tk
    w = 2 * np.pi * np.arange(N // 2 + 1) / P + 1j * c
    S = 0.5j * (drive / (w - omega_d) + np.conj(drive) / (w + omega_d))
    F = Tk * S
    F[0] *= 0.5
    if N % 2 == 0:
        F[-1] *= 0.5
    y = np.zeros(N, complex)
    y[: F.size] = F
    tau = np.arange(n) / fs
    x_on = (2 / P) * np.exp(c * tau) * scipy.fft.fft(y)[:n].real
    T_d = complex(np.asarray(transfer(np.asarray([omega_d + 0j])))[0])
    x_ss = (T_d * drive * np.exp(-1j * omega_d * tau)).real
    return x_ss - x_on


@functools.lru_cache(maxsize=8)
def paper_cavity_bar(f0_hz=paper.BAR_F0_HZ, q0=paper.BAR_Q0):
    """The paper's CavityBar with hinge calibrated to `f0_hz` and loss factor giving `q0`
    (:func:`analysis.beams.loss_factor_for_q`); the result is checked with ``CavityBar.modes``.
    """
    bar = Bar(**BAR_GEOMETRY, loss_factor=loss_factor_for_q(q0))
    cbar = CavityBar(bar, CAVITY_RADIUS, CAVITY_DEPTH).calibrate_hinge(f0_hz)
    mode = _fundamental(cbar, 0.0, f0_hz)
    if abs(mode.f_hz / f0_hz - 1) > 1e-6 or abs(mode.q / q0 - 1) > 1e-6:
        raise RuntimeError(f"bar calibration failed: {mode.f_hz} Hz, Q {mode.q}.")
    return cbar


def _fundamental(cbar, effective_mass, seed_hz):
    modes = cbar.modes(effective_mass, seeds_hz=[seed_hz])
    return min(modes, key=lambda r: abs(r.f_hz - seed_hz))


class VirtualBar:
    """The flex bar of the virtual rig, with its medium, piezo drive and accelerometer.

    Parameters
    ----------
    cavity_bar : analysis.beams.CavityBar, optional
        Default: :func:`paper_cavity_bar` (f₀ = 3014 Hz, Q₀ = 1004).
    piezo_coefficient : float
        Bending moment per volt of each pair of disks (N·m/V). A 6.35 mm × 3.18 mm PZT-5A disk
        (d₃₁ ≈ −190 pm/V, E ≈ 60 GPa) bonded at 1.75 cm from the neutral axis, top and bottom in
        antiphase, blocks ≈ 2.5 mN·m/V; with the bar's compliance about 1 mN·m/V reaches it.
    drive_position : float
        Distance of each pair from the centre (m): the disks sit 5 mm from each end.
    medium : Medium, optional
        Contents of the cavity (default empty).
    """

    def __init__(self, cavity_bar=None, *, piezo_coefficient=1.0e-3, drive_position=None,
                 medium=None):
        self.cavity_bar = paper_cavity_bar() if cavity_bar is None else cavity_bar
        if not (np.isfinite(piezo_coefficient) and piezo_coefficient > 0):
            raise ValueError(f"`piezo_coefficient` must be > 0, got {piezo_coefficient!r}.")
        self.piezo_coefficient = float(piezo_coefficient)
        half = BAR_GEOMETRY["length"] / 2
        if drive_position is None:
            drive_position = half - 0.005
        if not (0 < drive_position <= half):
            raise ValueError(f"`drive_position` must be in (0, {half}] m, got {drive_position!r}.")
        self.drive_position = float(drive_position)
        self.set_medium(EmptyMedium() if medium is None else medium)

    def set_medium(self, medium):
        """Fill the cavity with `medium` (clears the cached responses)."""
        self.medium = medium
        self._point = {}
        self._grid = {}

    def transfer(self, omega):
        """Acceleration under the cavity per volt on the benders, −ω² κ_p u(0) (complex ω)."""
        w = np.asarray(omega, complex)
        flat = w.ravel()
        u = np.empty(flat.shape, complex)
        for i in range(0, flat.size, _CHUNK):  # bounded memory: an 8×8 system per ω
            part = flat[i:i + _CHUNK]
            u[i:i + _CHUNK] = self.cavity_bar.drive_response(
                part, self.medium.effective_mass, self.drive_position,
                moment=self.piezo_coefficient)
        return (-(flat**2) * u).reshape(w.shape)

    def accel_per_volt(self, omega):
        """Cached steady-state acceleration per volt at one real angular frequency."""
        key = float(omega)
        hit = self._point.get(key)
        if hit is None:
            hit = complex(self.transfer(np.asarray([key + 0j]))[0])
            if len(self._point) > 4096:
                self._point.clear()
            self._point[key] = hit
        return hit

    def ringdown(self, omega_d, drive, sample_rate, n_samples):
        """Acceleration (m/s²) after the drive `drive` (V phasor) at `omega_d` is switched off."""
        def transfer(w):
            if w.size == 1 and w[0].imag == 0:
                return np.asarray([self.accel_per_volt(w[0].real)])
            return self.transfer(w)

        return ringdown_response(transfer, omega_d, drive, sample_rate, n_samples,
                                 grid=self._grid)
