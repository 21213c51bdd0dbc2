"""Rational continuation, paper Appendix B (Eq. `ztest`, Fig. `test_ratint`)."""

import numpy as np
import pytest

from analysis.rational import continuation


def F(z):
    """Appendix B's test function, Eq. `ztest`."""
    return -(1 / np.sin(z - (5 - 1j)) + 2 / np.sin(z - (7 - 0.1j)))


def _poles_in(lo, hi):
    """Poles of F with real part in [lo, hi]: z = a + kπ for a = 5 − i and 7 − 0.1i."""
    out = []
    for a in (5 - 1j, 7 - 0.1j):
        for k in range(-5, 6):
            z = a + k * np.pi
            if lo <= z.real <= hi:
                out.append(z)
    return np.array(out)


def _residue(z):
    # Residue of −c/sin(z − a) at z = a + kπ is −c/cos(kπ).
    for a, c in ((5 - 1j, 1.0), (7 - 0.1j, 2.0)):
        k = round(((z - a) / np.pi).real)
        if abs(z - a - k * np.pi) < 1e-9:
            return -c / np.cos(k * np.pi)
    raise AssertionError


X = np.linspace(3.0, 9.0, 20)
LINE = np.linspace(3.0, 9.0, 601) - 0.095j


@pytest.mark.parametrize("method", ["bulirsch-stoer", "aaa"])
def test_appendix_b_line_below_axis(method):
    r = continuation(X, F(X), method=method)
    assert r.method == method
    err = np.max(np.abs(r(LINE) / F(LINE) - 1))
    assert err < 1e-4  # the paper's bar is 1 %; DESIGN measured 1e-7 .. 1e-6


@pytest.mark.parametrize("method", ["bulirsch-stoer", "aaa"])
def test_appendix_b_poles_and_residues(method):
    truth = _poles_in(3.0, 9.0)
    # 3.858 − 0.1i, 5 − i, 7 − 0.1i, 8.142 − i
    assert truth.size == 4
    r = continuation(X, F(X), method=method)
    poles, res = r.poles(), r.residues()
    for z in truth:
        k = np.argmin(np.abs(poles - z))
        assert abs(poles[k] - z) < 1e-4
        assert abs(res[k] - _residue(z)) < 1e-3


def test_bulirsch_stoer_reproduces_a_rational_function_exactly():
    # Type (2, 3) through 6 points: the diagonal interpolant is the function itself.
    def R(z):
        return (z + 2) * (z - 0.5j) / ((z - 1 - 1j) * (z - 3 + 0.5j) * (z + 1 - 2j))

    x = np.linspace(0, 4, 6)
    r = continuation(x, R(x), method="bulirsch-stoer")
    z = np.array([0.3 - 0.4j, 2 + 2j, -5 + 1j, 10.0])
    assert np.allclose(r(z), R(z), rtol=1e-10)
    assert np.allclose(np.sort_complex(r.poles()),
                       np.sort_complex(np.array([1 + 1j, 3 - 0.5j, -1 + 2j])), atol=1e-9)


def test_interpolates_samples_and_keeps_shape():
    for method in ("bulirsch-stoer", "aaa"):
        r = continuation(X, F(X), method=method)
        assert np.allclose(r(X), F(X), rtol=1e-9)
        assert r(np.ones((2, 3)) * (6 - 0.1j)).shape == (2, 3)
        assert np.ndim(r(6.0 - 0.1j)) == 0


def test_aaa_support_points_at_most_half_for_exact_data():
    x = np.linspace(3, 9, 40)
    r = continuation(x, F(x))
    assert r.support_points.size <= 20


def test_aaa_noisy_data_clean_and_accurate():
    # Relative noise 1e-6, rtol at the noise level: no spurious poles near the window, and the
    # error on the line stays within the ~70x amplification DESIGN measured.
    rng = np.random.default_rng(1)
    x = np.linspace(3, 9, 200)
    y = F(x) * (1 + 1e-6 * (rng.standard_normal(200) + 1j * rng.standard_normal(200)) / 2**0.5)
    r = continuation(x, y, rtol=5e-6)
    err = np.max(np.abs(r(LINE) / F(LINE) - 1))
    assert err < 1e-3
    p = r.poles()
    near = p[(p.real > 3) & (p.real < 9) & (np.abs(p.imag) < 2)]
    truth = _poles_in(3.0, 9.0)
    # every pole near the window is a true one (no Froissart doublets left)
    for z in near:
        assert np.min(np.abs(truth - z)) < 1e-2


def test_aaa_doublet_removal_drops_spurious_poles(monkeypatch):
    # At a tolerance near the noise (2e-6 for noise 1e-6) AAA places poles among the samples;
    # the removal of Froissart doublets drops most of them (spurious: more than 0.01 from
    # every true pole of F, within 0.5 of the real axis). Measured: 9 removed, 13 → 5 left.
    import analysis.rational as rational

    rng = np.random.default_rng(2)
    x = np.linspace(3, 9, 200)
    y = F(x) * (1 + 1e-6 * (rng.standard_normal(200) + 1j * rng.standard_normal(200)) / 2**0.5)
    truth = _poles_in(2.0, 10.0)

    def spurious(r):
        p = r.poles()
        far = np.array([np.min(np.abs(truth - z)) > 1e-2 for z in p], bool)
        return int(np.sum(far & (p.real > 3) & (p.real < 9) & (np.abs(p.imag) < 0.5)))

    cleaned = continuation(x, y, rtol=2e-6)
    monkeypatch.setattr(rational, "CLEANUP_ROUNDS", 0)
    raw = continuation(x, y, rtol=2e-6)
    assert raw.doublets_removed == 0
    assert cleaned.doublets_removed > 0
    assert spurious(cleaned) <= spurious(raw) // 2
    assert np.max(np.abs(cleaned(LINE) / F(LINE) - 1)) < 1e-4


def test_aaa_default_rtol_on_noise_vs_tied_rtol():
    # Without a noise-tied tolerance AAA fits the noise with spurious pole-zero pairs that
    # sit near the real axis; with rtol a few times the noise level those are gone.
    rng = np.random.default_rng(2)
    x = np.linspace(3, 9, 200)
    y = F(x) * (1 + 1e-4 * (rng.standard_normal(200) + 1j * rng.standard_normal(200)) / 2**0.5)
    loose = continuation(x, y, max_terms=100)  # default rtol: fits the noise
    p = loose.poles()
    assert np.sum((p.real > 3) & (p.real < 9) & (np.abs(p.imag) < 0.05)) > 0
    tied = continuation(x, y, rtol=5e-4)
    p = tied.poles()
    spurious = p[(p.real > 3) & (p.real < 9) & (np.abs(p.imag) < 0.05)]
    assert spurious.size == 0
    err = np.max(np.abs(tied(LINE) / F(LINE) - 1))
    assert err < 3e-2
