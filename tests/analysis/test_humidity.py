"""The humidity-mediated contact law: isotherm, Kelvin condensation, log-time filling,
irreversible solid contact; checked against closed forms, not against the code's own output."""

import numpy as np
import pytest
from scipy import special

from analysis.humidity import (
    N_MODES,
    PAPER_CONTACTS,
    ContactLaw,
    adsorbed_layers,
    condensation_gap,
    contact_history,
    wetted_fraction,
)
from analysis.models import granular_column, humid_granular_column

HOUR = 3600.0


def test_gab_isotherm_limits():
    # Henry's law: θ ≈ c k H for H → 0; BET (k = 1) has θ = 1 at H = 1/(1 + √c)
    assert adsorbed_layers(1e-6, 10, 0.75) == pytest.approx(7.5e-6, rel=1e-4)
    assert adsorbed_layers(1 / (1 + np.sqrt(10)), 10, 1.0) == pytest.approx(1.0, rel=1e-12)
    h = np.linspace(0, 0.95, 50)
    assert np.all(np.diff(adsorbed_layers(h)) > 0)


def test_condensation_gap_is_kelvin_plus_films():
    # Eq. Kelvin: r_m = -1.04 nm / ln H at 26.5 °C, ≈ 10 nm at 90 %
    for H in (0.43, 0.73, 0.9):
        assert condensation_gap(H, 0.0) == pytest.approx(-1.04e-9 / np.log(H), rel=2e-3)
    assert condensation_gap(0.9, 1e-9) == pytest.approx(-1.04e-9 / np.log(0.9) + 2e-9, rel=2e-3)
    assert condensation_gap(0.0, 0.3e-9) == pytest.approx(0.6e-9)


def test_wetted_fraction_is_a_truncated_gaussian():
    assert wetted_fraction(15e-9, 15e-9, 5e-9) == pytest.approx(
        (0.5 - special.ndtr(-3)) / (1 - special.ndtr(-3)), rel=1e-12)
    assert wetted_fraction(0.0, 15e-9, 5e-9) == 0.0
    # the paper's picture: at 90 % a bridge engulfs a good part of the asperity gaps,
    # at 43 % almost none
    law = PAPER_CONTACTS
    assert law.wetted_equilibrium(0.43) < 0.01 < 0.1 < law.wetted_equilibrium(0.90)


def test_log_time_filling_matches_the_log_uniform_kernel():
    """At constant H after a step, w/w_eq = 1 − [E₁(t/τ₂) − E₁(t/τ₁)]/ln(τ₂/τ₁) (a log-uniform
    spread of filling times), ≈ linear in ln t for τ₁ ≪ t ≪ τ₂."""
    law = ContactLaw(tau_film=1.0)
    t = np.concatenate([[0.0], np.geomspace(1, 300 * HOUR, 3000)])
    H = np.where(t > 0, 0.9, 0.0)
    H[0] = 0.0
    st = contact_history(law, t, H)
    w_eq = law.wetted_equilibrium(0.9)
    t1, t2 = law.tau_min, law.tau_max
    ts = np.geomspace(10 * t1, t2 / 30, 12)
    exact = 1 - (special.exp1(ts / t2) - special.exp1(ts / t1)) / np.log(t2 / t1)
    got = np.interp(ts, t, st.wetted) / w_eq
    # N_MODES discrete populations stand for the continuous spread: ≈ 2 % at 16
    assert N_MODES == 16
    assert np.max(np.abs(got - exact)) < 0.03
    # ≈ log time: equal increments per half decade in the middle of the range
    mid = np.interp([HOUR, np.sqrt(10) * HOUR, 10 * HOUR], t, st.wetted)
    assert np.diff(mid)[1] == pytest.approx(np.diff(mid)[0], rel=0.15)


def test_step_convergence():
    t_end = 60 * HOUR
    h = lambda t: np.where(t < 20 * HOUR, 0.9, 0.03)  # noqa: E731
    ref = contact_history(PAPER_CONTACTS, t := np.linspace(0, t_end, 14401), h(t)).at(t_end)
    errs = []
    for n in (901, 1801):
        tt = np.linspace(0, t_end, n)
        st = contact_history(PAPER_CONTACTS, tt, h(tt)).at(t_end)
        errs.append(abs(st.solid - ref.solid) + abs(st.wetted - ref.wetted))
    assert errs[1] < 1e-3 and errs[1] < 0.7 * errs[0]


def test_drying_crushes_contacts_irreversibly():
    law = PAPER_CONTACTS
    t = np.linspace(0, 80 * HOUR, 4801)
    wet_then_dry = contact_history(law, t, np.where(t < 40 * HOUR, 0.9, 0.03))
    assert np.all(np.diff(wet_then_dry.solid) >= -1e-15)
    assert wet_then_dry.solid[-1] > 0.5 > law.solid_initial
    only_wetting = contact_history(law, t, np.full(t.size, 0.9))
    assert only_wetting.solid[-1] == pytest.approx(law.solid_initial)
    # the crushed state is stiffer and less damped than the first dry one
    first = law.properties(contact_history(law, t[:2], np.full(2, 0.03)).at(0.0))
    last = law.properties(wet_then_dry.at(t[-1]))
    assert last["solid_fraction"] > first["solid_fraction"]
    assert last["solid_stiffness"] > first["stiffness"] and last["solid_loss"] < first["loss"]


def test_stiffness_and_damping_rise_with_humidity():
    law = PAPER_CONTACTS
    t = np.array([0.0, 1.0])
    props = [law.properties(contact_history(law, t, np.full(2, h)).at(0.0))
             for h in (0.03, 0.43, 0.73, 0.90)]
    k = [p["stiffness"] for p in props]
    eta = [p["loss"] for p in props]
    assert np.all(np.diff(k[:3]) > 0) and np.all(np.diff(eta) > 0)
    # 90 %: liquid water beyond the structured layers screens the surface forces (softer
    # than at 73 %, even with its gaps filled) and damps: very broad
    assert law.surface_force(law.film(0.90)) < 0.5 * law.surface_force(law.film(0.73))
    assert k[3] < k[2] and eta[3] > 2 * eta[2]


def test_screened_surface_force():
    law = ContactLaw(stiffening_exponent=2.0, theta_ref=2.0, screening=0.5)
    assert law.surface_force(1.5) == pytest.approx(2.25)
    assert law.surface_force(3.0) == pytest.approx(4.0 * np.exp(-2.0))


def test_column_of_two_networks():
    w = 2 * np.pi * np.array([0.0, 500.0, 2000.0, 8000.0])
    c = {"solid_fraction": 0.25, "stiffness": 2.0, "loss": 0.3, "solid_stiffness": 5.0,
         "solid_loss": 0.05}
    m = humid_granular_column(w, c, dry_sound_speed=230.0)
    ref = 0.75 * granular_column(w, sound_speed=230 * np.sqrt(2), loss_tangent=0.3) \
        + 0.25 * granular_column(w, sound_speed=230 * np.sqrt(5), loss_tangent=0.05)
    assert np.allclose(m, ref, rtol=1e-12)
    assert m[0].real == pytest.approx(granular_column(0.0).real)  # M̃(0) = M₀
    assert np.all(w * m.imag >= 0)


def test_bad_input():
    with pytest.raises(ValueError, match="`gab_k`"):
        ContactLaw(gab_k=1.0)
    with pytest.raises(ValueError, match="`tau_max`"):
        ContactLaw(tau_min=10.0, tau_max=1.0)
    with pytest.raises(ValueError, match="strictly increasing"):
        contact_history(PAPER_CONTACTS, [0, 0], [0.1, 0.1])
    with pytest.raises(ValueError, match="fraction"):
        contact_history(PAPER_CONTACTS, [0, 1], [0.1, 1.2])
    with pytest.raises(ValueError, match="must lie in"):
        contact_history(PAPER_CONTACTS, [0, 1], [0.1, 0.2]).at(5.0)
    with pytest.raises(ValueError, match="sets"):
        humid_granular_column(1.0, {}, dry_sound_speed=200, sound_speed=3)
