"""Tests of analysis.beams: Timoshenko bar (Eq. `tim`), cavity bar (Appendix A), Eq. `pertheory`.

References are independent of the code under test: the paper's Table I, closed forms
(Euler–Bernoulli βL, the static deflection under end couples, Q = 1/η), and a direct
transfer-matrix (matrix-exponential) solve of the same boundary-value problem.
"""

import numpy as np
import pytest
import scipy.linalg

from analysis.beams import Bar, CavityBar, euler_bernoulli_fundamental

RHO, VC, VS = 7830.0, 5800.0, 3100.0
ETA = 1 / 1004


def table_one_bar(flex_across_cm):
    """Table I bar 20.32 × 3.05 × 3.81 cm flexing across the given side."""
    other = {3.05: 3.81, 3.81: 3.05}[flex_across_cm]
    return Bar(0.2032, other / 100, flex_across_cm / 100, RHO, VC, VS)


@pytest.fixture(scope="module")
def paper_bar():
    """The paper's cavity bar, lossy (Q₀ = 1004), hinge calibrated to f₀ = 3014 Hz."""
    bar = Bar(0.2032, 0.0381, 0.0318, RHO, VC, VS, loss_factor=ETA)
    return CavityBar(bar, 0.0127, 0.0307).calibrate_hinge(3014.0)


# ---------------------------------------------------------------------------- the bar alone

def test_moduli_from_wave_speeds():
    bar = Bar(0.2, 0.03, 0.03, RHO, VC, VS)
    mu = RHO * VS**2
    nu = (VC**2 - 2 * VS**2) / (2 * (VC**2 - VS**2))
    assert bar.shear_modulus == pytest.approx(mu, rel=1e-14)
    # E = 2μ(1 + ν), and V_c² = (λ + 2μ)/ρ with λ = 2μν/(1 − 2ν).
    assert bar.young_modulus == pytest.approx(2 * mu * (1 + nu), rel=1e-13)
    lam = 2 * mu * nu / (1 - 2 * nu)
    assert (lam + 2 * mu) / RHO == pytest.approx(VC**2, rel=1e-13)
    assert bar.second_moment == pytest.approx(0.03 * 0.03**3 / 12, rel=1e-14)


@pytest.mark.parametrize("side, full, simple", [(3.05, 3529.0, 3793.0), (3.81, 4260.0, 4741.0)])
def test_table_one(side, full, simple):
    """Paper Table I: Timoshenko ('full') and simple theory, within 0.15 %."""
    bar = table_one_bar(side)
    fundamental = bar.modes(1000.0, 8000.0)[0]
    assert fundamental.f_hz == pytest.approx(full, rel=1.5e-3)
    assert bar.euler_bernoulli_frequency() == pytest.approx(simple, rel=1.5e-3)
    # The simple theory is the Timoshenko one without shear and rotary inertia: it is higher.
    assert bar.euler_bernoulli_frequency() > fundamental.f_hz


def test_euler_bernoulli_closed_forms():
    bar = table_one_bar(3.81)
    # βL = 4.730040745 (cos βL cosh βL = 1) through the point-mass solver with m = 0.
    assert euler_bernoulli_fundamental(bar) == pytest.approx(
        bar.euler_bernoulli_frequency(), rel=1e-12)
    # A huge centre mass clamps the centre: each half is a cantilever of length L/2,
    # β(L/2) = 1.875104069 (cos βl cosh βl = −1).
    ell = bar.length / 2
    c = np.sqrt(bar.young_modulus * bar.second_moment / (bar.density * bar.area))
    f_cantilever = 1.8751040687119611**2 / (2 * np.pi * ell**2) * c
    assert euler_bernoulli_fundamental(bar, point_mass=1e7) == pytest.approx(
        f_cantilever, rel=1e-6)


def test_timoshenko_tends_to_euler_bernoulli_for_a_slender_bar():
    slender = Bar(2.0, 0.01, 0.01, RHO, VC, VS)        # L/h = 200
    f_t = slender.modes(10.0, 100.0)[0].f_hz
    f_eb = slender.euler_bernoulli_frequency()
    # Leading Timoshenko correction is O((h/L)²) ~ 1e-4.
    assert f_t < f_eb
    assert f_t == pytest.approx(f_eb, rel=5e-4)


def test_bar_loss_factor_gives_q():
    bar = Bar(0.2032, 0.0381, 0.0318, RHO, VC, VS, loss_factor=ETA)
    for mode in bar.modes(1000.0, 30000.0):
        assert mode.q == pytest.approx(1004.0, rel=5e-3)
        assert mode.omega.imag < 0


def test_bar_modes_alternate_symmetric_antisymmetric_and_reach_high_frequency():
    bar = table_one_bar(3.81)
    modes = bar.modes(1000.0, 60000.0)
    f = np.array([m.f_hz for m in modes])
    assert np.all(np.isfinite(f)) and np.all(np.diff(f) > 0)
    assert len(modes) >= 8
    # Every mode found is a zero of the independent transfer-matrix determinant (free–free,
    # whole bar): the smallest singular value of the end-to-end 2×2 map is ~0 relative.
    for mode in modes[:6]:
        assert _free_free_residual(bar, mode.omega.real) < 1e-7


def _free_free_residual(bar, omega):
    """|det| / scale of the whole-bar free–free condition by the matrix exponential."""
    T = scipy.linalg.expm(_system_matrix(bar, omega, 0.0) * bar.length)
    # Start free (Q = M = 0) with unknown (w, ψ); end Q = M = 0.
    D = T[2:4, 0:2]
    return abs(np.linalg.det(D)) / np.prod(np.linalg.norm(D, axis=1))


def _system_matrix(bar, omega, eta):
    """y′ = A y for y = (w, ψ, Q, M), two-field Timoshenko beam (SI units)."""
    e = bar.young_modulus * (1 - 1j * eta)
    kga = bar.shear_coefficient * bar.shear_modulus * (1 - 1j * eta) * bar.area
    rho_a, rho_i = bar.density * bar.area, bar.density * bar.second_moment
    return np.array([
        [0, 1, 1 / kga, 0],
        [0, 0, 0, 1 / (e * bar.second_moment)],
        [-rho_a * omega**2, 0, 0, 0],
        [0, -rho_i * omega**2, -1, 0],
    ], dtype=complex)


def _reference_drive(cbar, omega, m_tilde, d, moment):
    """u(0) by transfer matrices: centre state (w0, ξM0, −mω²w0/2, M0), jump M by −C at d."""
    bar = cbar.bar
    eta = bar.loss_factor
    ell = bar.length / 2
    m = m_tilde - cbar.missing_mass
    xi = cbar.hinge / (1 - 1j * eta)
    A = _system_matrix(bar, omega, eta)
    T1, T2 = scipy.linalg.expm(A * d), scipy.linalg.expm(A * (ell - d))
    basis = np.array([[1, 0], [0, xi], [-m * omega**2 / 2, 0], [0, 1]], dtype=complex)
    jump = np.array([0, 0, 0, -moment], dtype=complex)
    G = T2 @ T1 @ basis            # end state per unit (w0, M0)
    r = T2 @ jump
    w0, _ = np.linalg.solve(G[2:4], -r[2:4])
    return w0


def _reference_det(cbar, omega, m_tilde):
    """Centre-to-end 2×2 determinant of Appendix A by the matrix exponential."""
    bar = cbar.bar
    eta = bar.loss_factor
    m = m_tilde - cbar.missing_mass
    xi = cbar.hinge / (1 - 1j * eta)
    T = scipy.linalg.expm(_system_matrix(bar, omega, eta) * bar.length / 2)
    basis = np.array([[1, 0], [0, xi], [-m * omega**2 / 2, 0], [0, 1]], dtype=complex)
    return np.linalg.det((T @ basis)[2:4])


# ---------------------------------------------------------------------------- the cavity bar

def test_no_cavity_limit_reproduces_bar_modes():
    """ξ = 0 and M̃ = M_h (Appendix A's check) gives the free bar's symmetric modes."""
    bar = table_one_bar(3.81)
    cbar = CavityBar(bar, 0.0127, 0.02, hinge=0.0)
    free = [m.f_hz for m in bar.modes(1000.0, 60000.0)]
    symmetric = free[0::2]            # modes alternate symmetric / antisymmetric
    found = cbar.modes(cbar.missing_mass, seeds_hz=[f * 1.01 for f in symmetric])
    assert len(found) == len(symmetric)
    for f_ref, mode in zip(symmetric, found, strict=True):
        assert mode.f_hz == pytest.approx(f_ref, rel=1e-10)
        assert abs(mode.omega.imag) < 1e-8 * mode.omega.real


def test_calibration_and_q(paper_bar):
    empty = paper_bar.modes(0.0)
    assert empty[0].f_hz == pytest.approx(3014.0, rel=1e-9)
    assert empty[0].q == pytest.approx(1004.0, rel=5e-3)
    assert paper_bar.hinge > 0
    stiff = CavityBar(paper_bar.bar, 0.0127, 0.0307, hinge=0.0)
    assert stiff.fundamental().f_hz > 3014.0          # the hinge lowers the fundamental
    # The calibrated bar's determinant vanishes at the fundamental by the independent solve.
    w0 = empty[0].omega
    scale = abs(_reference_det(paper_bar, w0 * 1.01, 0.0))
    assert abs(_reference_det(paper_bar, w0, 0.0)) < 1e-8 * scale


def test_calibrate_rejects_unreachable_frequency(paper_bar):
    with pytest.raises(ValueError, match="f0_hz"):
        paper_bar.calibrate_hinge(5000.0)
    with pytest.raises(ValueError, match="f0_hz"):
        paper_bar.calibrate_hinge(-1.0)


def test_constant_mass_root_is_exact_scaling_of_lossless_root(paper_bar):
    """With uniform loss and a real constant M̃, ω = ω_lossless·√(1 − iη) exactly."""
    lossless_bar = Bar(0.2032, 0.0381, 0.0318, RHO, VC, VS)
    lossless = CavityBar(lossless_bar, 0.0127, 0.0307, hinge=paper_bar.hinge)
    for m in (0.05, 0.3, 1.0):
        w_lossy = paper_bar.modes(m)[0].omega
        w_real = lossless.modes(m)[0].omega
        assert abs(w_real.imag) < 1e-9 * w_real.real
        assert w_lossy == pytest.approx(w_real.real * np.sqrt(1 - 1j * ETA), rel=1e-10)
        # And it is a zero of the independent transfer-matrix determinant.
        scale = abs(_reference_det(paper_bar, w_lossy * 1.01, m))
        assert abs(_reference_det(paper_bar, w_lossy, m)) < 1e-8 * scale


def test_frequency_dependent_complex_mass(paper_bar):
    """A lossy, frequency-dependent M̃ (a damped oscillator): roots are zeros of the reference."""
    w_g, q_g, m_g = 2 * np.pi * 2500.0, 5.0, 0.2

    def m_tilde(omega):            # a grain-like resonance; pole in the lower half plane
        return m_g * w_g**2 / (w_g**2 - 1j * omega * w_g / q_g - omega**2)

    roots = paper_bar.modes(m_tilde, seeds_hz=[2000.0, 3300.0])
    assert len(roots) == 2
    for r in roots:
        assert r.omega.imag < 0
        ref = abs(_reference_det(paper_bar, r.omega, m_tilde(r.omega)))
        scale = abs(_reference_det(paper_bar, r.omega * 1.01, m_tilde(r.omega * 1.01)))
        assert ref < 1e-8 * scale


def test_i1_and_modal_mass(paper_bar):
    i1 = paper_bar.i1()
    # Paper: I₁ ≈ 2.1 (uniform-density convention); consistent with the model, ≈ 2.28.
    assert paper_bar.i1(include_cavity=False) == pytest.approx(2.1, abs=0.05)
    assert 2.0 < i1 < 2.5
    # I₁ by a different method: the exact root of the loaded bar's determinant for a tiny
    # point mass m gives dω/dm = −ω₀I₁/(2M₀) (Eq. `pertheory`); Richardson on m, 2m removes
    # the O(m²) term. The modal integral (modal_mass) must agree with it.
    w0 = paper_bar.fundamental().omega
    m = 1e-5
    wa, wb = (paper_bar.modes(k * m, seeds_hz=[3014.0])[0].omega for k in (1, 2))
    slope = 2 * (wa - w0) / m - (wb - w0) / (2 * m)
    i1_roots = -2 * paper_bar.mass * slope / w0
    assert abs(i1_roots.imag) < 1e-9 * i1_roots.real
    assert i1 == pytest.approx(i1_roots.real, rel=3e-9)  # agree to 3e-10
    assert paper_bar.modal_mass() == pytest.approx(paper_bar.mass / i1_roots.real, rel=3e-9)
    # A uniform free–free Euler–Bernoulli bar: I₁ = w(0)²/mean(w²) = 1.4737 (closed form of
    # the βL = 4.730 mode, normalised ∫w² = L so that w(end)² = 4).
    slender = CavityBar(Bar(2.0, 0.01, 0.01, RHO, VC, VS), 0.0, 0.0)
    bl = 4.730040744862704
    sigma = (np.cosh(bl) - np.cos(bl)) / (np.sinh(bl) - np.sin(bl))
    x = 0.5
    w_mid = (np.cosh(bl * x) + np.cos(bl * x) - sigma * (np.sinh(bl * x) + np.sin(bl * x)))
    assert slender.i1() == pytest.approx(w_mid**2, rel=2e-4)


def test_perturbation_theory_is_first_order(paper_bar):
    """modes() − (ω₀ + Δω) = O(M̃²) for a small complex, frequency-dependent added mass."""
    w0 = paper_bar.fundamental().omega

    def errors(eps):
        def m(omega):
            return eps * (1 + 0.5j) * (omega / w0) ** 0.5
        exact = paper_bar.modes(m, seeds_hz=[3014.0])[0].omega
        shift = paper_bar.perturbation_shift(m)
        return abs(exact - w0 - shift), abs(shift)

    e1, s1 = errors(2e-3)
    e2, s2 = errors(4e-3)
    assert s2 == pytest.approx(2 * s1, rel=1e-12)
    assert e1 < 1e-2 * s1
    assert e2 / e1 == pytest.approx(4.0, rel=0.05)
    # Eq. `pertheory` by hand: Δω = −ω₀I₁M̃/(2M₀), M̃ = 1 g.
    assert paper_bar.perturbation_shift(1e-3) == pytest.approx(
        -w0 * paper_bar.i1() * 1e-3 / (2 * paper_bar.mass), rel=1e-14)


def test_large_mass_asymptote(paper_bar):
    """Heavy loads: the fundamental keeps falling but stays finite (Fig. `baraddedmass`)."""
    f = [paper_bar.modes(m)[0].f_hz for m in (0.0, 0.25, 1.0, 10.0)]
    assert np.all(np.diff(f) < 0)
    assert f[-1] > 0.1 * f[0]


# ---------------------------------------------------------------------------- driven bar

def test_drive_static_limit_closed_form():
    """ω → 0: moment M = C on |x| < d, Q = 0, zero total momentum (closed form)."""
    bar = Bar(0.2032, 0.0381, 0.0318, RHO, VC, VS)
    cbar = CavityBar(bar, 0.0127, 0.0307, hinge=2e-6)
    m_tilde, d, C = 0.3, 0.08, 2.0
    m = m_tilde - cbar.missing_mass
    ei, rho_a, ell, xi = bar.young_modulus * bar.second_moment, bar.density * bar.area, \
        bar.length / 2, cbar.hinge
    # w = w0 + ξCx + Cx²/2EI on [0, d]; linear with slope ψ_d beyond.
    psi_d = xi * C + C * d / ei
    wd_minus_w0 = xi * C * d + C * d**2 / (2 * ei)
    integral_minus_w0 = (xi * C * d**2 / 2 + C * d**3 / (6 * ei) + wd_minus_w0 * (ell - d)
                         + psi_d * (ell - d) ** 2 / 2)
    w0 = -2 * rho_a * integral_minus_w0 / (2 * rho_a * ell + m)
    u = cbar.drive_response(2 * np.pi * 0.5, m_tilde, d, moment=C)
    assert complex(u) == pytest.approx(w0, rel=1e-6)


def test_drive_matches_transfer_matrix_solve(paper_bar):
    d = 0.09
    for omega in (2 * np.pi * 1500.0, 2 * np.pi * 3014.0, 2 * np.pi * (8000.0 - 2000.0j),
                  2 * np.pi * (12000.0 + 500.0j)):
        u = paper_bar.drive_response(np.array([omega]), 0.05 + 0.01j, d, moment=1.5)[0]
        assert u == pytest.approx(_reference_drive(paper_bar, omega, 0.05 + 0.01j, d, 1.5),
                                  rel=1e-8)


def test_drive_at_the_free_end(paper_bar):
    """d = L/2: the couple is an end moment M(L/2) = C; same transfer-matrix reference."""
    ell = paper_bar.bar.length / 2
    for omega in (2 * np.pi * 2000.0, 2 * np.pi * (3014.0 - 5.0j)):
        u = complex(paper_bar.drive_response(omega, 0.02, ell, moment=0.7))
        assert u == pytest.approx(_reference_drive(paper_bar, omega, 0.02, ell, 0.7), rel=1e-8)
    # Continuous as the drive point approaches the end.
    near = complex(paper_bar.drive_response(2 * np.pi * 2000.0, 0.02, ell * (1 - 1e-9)))
    end = complex(paper_bar.drive_response(2 * np.pi * 2000.0, 0.02, ell))
    assert near == pytest.approx(end, rel=1e-6)


def test_drive_peaks_at_the_mode_and_has_its_pole(paper_bar):
    from analysis.roots import muller
    m = 0.05
    mode = paper_bar.modes(m)[0]
    # Fine real scan: |u| peaks at Re ω_R (to the 0.3 mHz grid).
    f = np.linspace(mode.f_hz - 5, mode.f_hz + 5, 20001)
    u = paper_bar.drive_response(2 * np.pi * f, m, 0.09)
    assert f[np.argmax(np.abs(u))] == pytest.approx(mode.f_hz, abs=2e-3)
    # 1/u continued to complex ω vanishes at the mode.
    r = muller(lambda z: 1 / paper_bar.drive_response(np.array([z]), m, 0.09)[0],
               mode.omega * (1 + 1e-3))
    assert r.converged
    assert r.root == pytest.approx(mode.omega, rel=1e-10)


def test_drive_vectorised_and_callable_mass(paper_bar):
    w = 2 * np.pi * np.linspace(500.0, 20000.0, 7) * (1 - 0.01j)
    const = paper_bar.drive_response(w, 0.2, 0.09)
    calls = paper_bar.drive_response(w, lambda om: np.full(np.shape(om), 0.2 + 0j), 0.09)
    single = [complex(paper_bar.drive_response(x, 0.2, 0.09)) for x in w]
    np.testing.assert_allclose(calls, const, rtol=1e-14)
    np.testing.assert_allclose(single, const, rtol=1e-12)
    assert paper_bar.drive_response(w.reshape(7, 1), 0.2, 0.09).shape == (7, 1)
    # A callable that only takes scalars is evaluated point by point.
    scalar_only = paper_bar.drive_response(w, lambda om: 0.2 + 0 * complex(om), 0.09)
    np.testing.assert_allclose(scalar_only, const, rtol=1e-14)
    # Linear in the moment.
    np.testing.assert_allclose(paper_bar.drive_response(w, 0.2, 0.09, moment=3.0),
                               3.0 * const, rtol=1e-13)


# ---------------------------------------------------------------------------- no overflow

def test_high_modes_and_far_from_axis_stay_finite(paper_bar):
    # Muller finds symmetric modes near 50 kHz (past the thickness-shear cutoff region).
    bar = table_one_bar(3.81)
    cbar = CavityBar(bar, 0.0127, 0.02)
    high = [m for m in bar.modes(40000.0, 60000.0)]
    found = cbar.modes(cbar.missing_mass, seeds_hz=[m.f_hz * 1.002 for m in high])
    for mode in found:
        assert min(abs(mode.f_hz - h.f_hz) for h in high) < 1e-8 * mode.f_hz
    assert len(found) >= 2
    # Far from the real axis, large |ω|: finite values, drive and determinant.
    far = 2 * np.pi * np.array([5e4 - 4e4j, 1e6 - 5e5j, 3e3 + 6e3j, 2e5 - 1e3j, 1e7 - 1e6j])
    det = paper_bar.determinant(far, 0.1)
    u = paper_bar.drive_response(far, 0.1, 0.09)
    assert np.all(np.isfinite(det)) and np.all(det != 0)
    assert np.all(np.isfinite(u))
    # Where the plain transfer matrix is still accurate, they agree.
    omega = 2 * np.pi * (5e4 - 4e3j)
    assert paper_bar.drive_response(omega, 0.1, 0.09) == pytest.approx(
        _reference_drive(paper_bar, omega, 0.1, 0.09, 1.0), rel=1e-6)


def test_determinant_is_analytic_with_reference(paper_bar):
    """With a fixed reference, det is analytic: a Cauchy integral around a mode counts 1."""
    mode = paper_bar.modes(0.1)[0].omega
    radius = 0.02 * abs(mode)
    theta = np.linspace(0, 2 * np.pi, 2001)[:-1]
    z = mode + radius * np.exp(1j * theta)
    f = paper_bar.determinant(z, 0.1, omega_ref=mode)
    phase = np.unwrap(np.angle(f))
    winding = (phase[-1] - phase[0] + np.angle(f[0] / f[-1])) / (2 * np.pi)
    assert round(winding) == 1


def test_determinant_smooth_across_basis_switches(paper_bar):
    """No jumps where a wavenumber changes representation (≈ 0.7 kHz, near the ≈ 50 kHz
    thickness-shear cutoff) on or off the axis: second differences stay at the smooth level."""
    f = np.arange(100.0, 60000.0, 2.0)
    for tilt in (0.0, -0.02j, 0.05j):
        F = paper_bar.determinant(2 * np.pi * f * (1 + tilt), 0.1, omega_ref=2 * np.pi * 3000)
        d2 = np.abs(F[2:] - 2 * F[1:-1] + F[:-2])
        assert np.all(d2 < 1e-3 * (np.abs(F[2:]) + np.abs(F[1:-1]) + np.abs(F[:-2])))


# ---------------------------------------------------------------------------- bad input

@pytest.mark.parametrize("kwargs, match", [
    (dict(length=-1.0), "length"),
    (dict(width=0.0), "width"),
    (dict(thickness=np.nan), "thickness"),
    (dict(density="steel"), "density"),
    (dict(vc=3000.0), "vc"),
    (dict(loss_factor=-0.1), "loss_factor"),
    (dict(loss_factor=1.5), "loss_factor"),
    (dict(shear_coefficient=0.0), "shear_coefficient"),
])
def test_bar_bad_input(kwargs, match):
    args = dict(length=0.2, width=0.03, thickness=0.03, density=RHO, vc=VC, vs=VS)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        Bar(**args)


def test_cavity_bar_bad_input(paper_bar):
    bar = paper_bar.bar
    with pytest.raises(ValueError, match="cavity_radius"):
        CavityBar(bar, 0.03, 0.01)
    with pytest.raises(ValueError, match="cavity_depth"):
        CavityBar(bar, 0.01, 0.04)
    with pytest.raises(ValueError, match="hinge"):
        CavityBar(bar, 0.01, 0.01, hinge=-1.0)
    with pytest.raises(ValueError, match="bar"):
        CavityBar("bar", 0.01, 0.01)
    with pytest.raises(ValueError, match="f_max_hz"):
        bar.modes(5000.0, 1000.0)
    with pytest.raises(ValueError, match="drive_position"):
        paper_bar.drive_response(1e4, 0.0, 0.11)
    with pytest.raises(ValueError, match="drive_position"):
        paper_bar.drive_response(1e4, 0.0, -0.01)
    with pytest.raises(ValueError, match="omega"):
        paper_bar.drive_response(np.array([1e4, np.nan]), 0.0, 0.05)
    with pytest.raises(ValueError, match="omega"):
        paper_bar.drive_response(np.array([]), 0.0, 0.05)
    with pytest.raises(ValueError, match="omega"):
        paper_bar.drive_response(0.0, 0.0, 0.05)
    with pytest.raises(ValueError, match="effective_mass"):
        paper_bar.drive_response(1e4, "sand", 0.05)
    with pytest.raises(ValueError, match="effective_mass"):
        paper_bar.modes(np.nan)
    with pytest.raises(ValueError, match="effective_mass"):
        paper_bar.drive_response(np.array([1e4, 2e4]), lambda om: om * np.nan, 0.05)
    with pytest.raises(ValueError, match="seeds_hz"):
        paper_bar.modes(0.0, seeds_hz=[])
    with pytest.raises(ValueError, match="seed_hz"):
        paper_bar.find_mode(0.0, -3000.0)
    with pytest.raises(AttributeError, match="immutable"):
        paper_bar.hinge = 0.0
    with pytest.raises(AttributeError, match="immutable"):
        bar.loss_factor = 0.1
