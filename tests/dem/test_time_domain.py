"""The time-domain engine reproduces the linear response's M̃(ω) (issue 6).

A frictionless box prepared by the engine is taken to its static state, shaken by a smooth step
of the cup small enough that every contact stays closed and within a fraction of a percent of
its static overlap, and F̂/Â (Eq. `netforce`) is compared with the direct solve of the
linearised equations (`simulators.dem.response`) of the same static packing with the engine's
damping law (η_n = β√(m* k_n) on pairs and walls, no air drag, geometric stiffness). The 2 %
bound is the issue's; measured: ≤ 0.12 % on the 200-grain box, ≤ 1.1 % on the 20-grain one,
set by the engine's first-order damping term at high frequency (it uses the half-step
velocity; halving dt halves the error, `benchmarks/bench_time_domain.py --dt-fraction`) and by
ringing cut off at the end of the record at low frequency.
"""

import numpy as np
import pytest
from committed import committed_packing

from simulators.dem.response import linear_response


def _compare(n, young, freq, duration, cache=None):
    from simulators.dem import box_scene, prepare
    from simulators.dem.time_domain import time_domain_effective_mass

    if n == 20:
        pk = committed_packing("box20_mu0_soft")
    else:
        pk = prepare(box_scene(n, friction=0.0, young=young), cache=cache)
    m_td, info = time_domain_effective_mass(pk, freq, duration=duration)
    st = info["packing"]
    ref = linear_response(st, damping="local", beta=info["beta"], geometric=True,
                          air=False).direct(info["omega"])["total"]
    return m_td, ref, info


def _check_linear_regime(info):
    s = info["static"]
    # forces balanced at the round-off floor of the overlaps (eps |x| / δ: 1e-10 of the weight
    # for E = 411 MPa, 4e-8 for 41 GPa), far below the drive's modulation of gravity (1e-3)
    assert s["residual"] < 1e-6
    assert s["min_eigenvalue"] > -1e-9 * s["eigenvalues"].max()   # a minimum (zero modes ok)
    assert not info["opened"] and not info["closed"]
    # every contact stays far from opening (the committed 20-grain box: 0.14 at its weakest
    # contact; opening is 1)
    assert info["max_overlap_change"] < 0.3
    assert info["tail"] < 1e-3 * info["signal"]  # the response has rung down


def test_time_domain_matches_linear_response_small_box():
    """20 grains (soft, E = 411 MPa, committed in tests/data): a quick version of the check
    below (≈ 15 s)."""
    f = np.array([500.0, 1000, 2000, 3000, 5000, 7000, 10000])
    m_td, ref, info = _compare(20, 4.11e8, f, 0.04)
    err = np.abs(m_td - ref) / np.abs(ref)
    print("\n" + "\n".join(f"{a:7.0f} Hz: rel err {e:.2e}" for a, e in zip(f, err, strict=True)))
    _check_linear_regime(info)
    assert err.max() <= 0.02


@pytest.mark.slow
def test_time_domain_matches_linear_response_box(tmp_path):
    """200 grains, E = 41.1 GPa (main resonance ≈ 5 kHz, inside the band), 0.5–10 kHz.

    ≈ 6 min: ≈ 0.2 s of damped settling (2.7e6 steps) and a 0.12 s record (1.4e6 steps), long
    enough for a narrow mode at 1.5 kHz to ring down (60 ms leaves 3 % there).
    """
    f = np.array([500.0, 700, 1000, 1500, 2000, 3000, 4000, 5000, 6000, 7000, 8500, 10000])
    m_td, ref, info = _compare(200, 41.1e9, f, 0.12, cache=tmp_path)
    err = np.abs(m_td - ref) / np.abs(ref)
    print("\n" + "\n".join(f"{a:7.0f} Hz: M/M0 {m / info['packing'].total_mass:.4f}, rel err "
                           f"{e:.2e}" for a, m, e in zip(f, m_td, err, strict=True)))
    _check_linear_regime(info)
    # the band is resonant: M̃ changes sign and its imaginary part peaks inside it
    assert np.ptp(ref.real) > 0.5 * info["packing"].total_mass
    assert err.max() <= 0.02
