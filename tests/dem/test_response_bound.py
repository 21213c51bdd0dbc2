"""The reduced model's error bound (`ReducedModel.build`): the tolerance asked is the one got.

On the committed 500-grain cup through its main resonance (100 Hz–10 kHz, 300 frequencies,
|M̃| from 3.2 M₀ at the peak down to 0.16 M₀), against direct sparse solves at every 10th
frequency, errors relative to |M̃(ω)|. The change-based estimate of two sessions ago reported
3.8e-7 for a true error of 8.5e-6 here (tol 1e-6, 1 000 frequencies); the bisection bound of
the last one held but delivered 7.4e-13 for 1e-6 (13 shifts, the nested-model estimate: 7).
"""

import numpy as np
import pytest
from committed import committed_packing

from simulators.dem.reduced_model import ReducedModel
from simulators.dem.response import linear_response

OMEGA = 2 * np.pi * np.geomspace(100.0, 1e4, 300)
CHECKED = np.arange(0, OMEGA.size, 10)


@pytest.fixture(scope="module")
def cup():
    sysm = linear_response(committed_packing("cup500"))
    return sysm, sysm.direct(OMEGA[CHECKED])["total"]


def _estimate_and_true(cup, **kw):
    sysm, ref = cup
    rom = ReducedModel.build(sysm, OMEGA, **kw)
    true = np.abs(rom.evaluate(OMEGA)["total"][CHECKED] - ref) / np.abs(ref)
    print(f"\n{kw}: {len(rom.shifts)} shifts, basis {rom.size}, estimate {rom.estimate:.2e}, "
          f"true max {true.max():.2e}, min estimate/true {np.min(rom.estimates[CHECKED] / true):.3g}")
    return rom, rom.estimates[CHECKED], true


def test_asking_1e6_delivers_1e6_and_the_estimate_bounds_the_error(cup):
    """Measured: 7 shifts, estimate 7.2e-7 ≤ tol, true max 2.7e-9, estimate/true ≥ 12 at every
    checked frequency (median 350); the build's own three check solves pass."""
    rom, est, true = _estimate_and_true(cup, tol=1e-6)
    assert rom.estimate <= 1e-6
    assert true.max() <= 1e-6
    assert np.all(est >= true)
    assert len(rom.checks) == 3 and all(t <= e for _, e, t in rom.checks)


def test_the_estimate_bounds_the_error_of_a_model_stopped_early(cup):
    """A model cut short at 4 shifts of 6 + 8 Arnoldi steps (error ~1e-2, far from converged)
    still reports an estimate above its true error everywhere: measured estimate 0.23, true
    max 1.8e-2, estimate/true ≥ 7.1."""
    with pytest.warns(RuntimeWarning, match="error estimate"):
        rom, est, true = _estimate_and_true(cup, tol=1e-6, max_shifts=4, moments=6)
    assert rom.estimate > 1e-6 and true.max() > 1e-3      # stopped early, and says so
    assert np.all(est >= true)


def test_the_estimate_bounds_the_error_on_a_box_through_its_resonances():
    """The 300-grain box (μ = 0.5) over 2–100 kHz (|M̃| from 2.3 M₀ down to 0.24 M₀), tol 1e-8:
    measured 7 shifts, estimate 2.5e-9, true max 2.2e-11, estimate/true ≥ 8.7 at every 10th of
    300 frequencies (tol 1e-6: 6 shifts, true 2.3e-11, ratio ≥ 5.4)."""
    omega = 2 * np.pi * np.geomspace(2e3, 1e5, 300)
    sysm = linear_response(committed_packing("box300_mu05"))
    ref = sysm.direct(omega[CHECKED])["total"]
    rom = ReducedModel.build(sysm, omega, tol=1e-8)
    true = np.abs(rom.evaluate(omega)["total"][CHECKED] - ref) / np.abs(ref)
    assert rom.estimate <= 1e-8
    assert true.max() <= 1e-8
    assert np.all(rom.estimates[CHECKED] >= true)
