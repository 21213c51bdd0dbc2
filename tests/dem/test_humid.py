"""The DEM packing in the glove box (`simulators.dem.humid`): contact classes, the law's
coefficients, the affine pencil against the plain linear response, and the one reduced basis
against direct sparse solves on the committed 500-grain cup."""

import numpy as np
import pytest
from committed import committed_packing
from test_response import lattice

from analysis.humidity import PAPER_CONTACTS, ContactState
from simulators.dem.humid import (
    HumidDEM,
    class_coefficients,
    contact_classes,
    glovebox_model,
)
from simulators.dem.response import linear_response
from simulators.glovebox import HOUR, GloveBoxScene

W_G = 2 * np.pi * 2000.0


def _state(s=0.3, k=1.7, eta=0.2, ks=4.72, etas=0.05):
    return {"solid_fraction": s, "stiffness": k, "loss": eta, "solid_stiffness": ks,
            "solid_loss": etas}


def test_contact_classes_partition():
    pc, wc = contact_classes(1000, 37, 8, seed=3)
    allc = np.concatenate([pc, wc])
    counts = np.bincount(allc, minlength=8)
    assert counts.sum() == 1037 and counts.max() - counts.min() <= 1
    pc2, _ = contact_classes(1000, 37, 8, seed=3)
    assert np.array_equal(pc, pc2)
    assert not np.array_equal(pc, contact_classes(1000, 37, 8, seed=4)[0])
    with pytest.raises(ValueError, match="n_classes"):
        contact_classes(3, 1, 8)


def test_class_coefficients_mean_what_the_continuum_means():
    S = 2.5
    k, b = class_coefficients(_state(s=0.3), 8, S, W_G)
    # s = 0.3 of 8 classes: 2 solid, the third 40 % solid, the other five humid
    assert np.allclose(k[:2], S * 4.72) and np.allclose(k[3:], S * 1.7)
    assert k[2] == pytest.approx(S * (0.6 * 1.7 + 0.4 * 4.72))
    # Kelvin–Voigt: at ω_ref = ω_g √κ the complex stiffness is S κ (1 − iη), the loss tangent
    # at the network's resonance, as granular_column's χ = 1 − iω tanδ/ω_ref (V = V₀√κ)
    for c, kappa, eta in ((0, 4.72, 0.05), (7, 1.7, 0.2)):
        w = W_G * np.sqrt(kappa)
        assert k[c] - 1j * w * b[c] == pytest.approx(S * kappa * (1 - 1j * eta), rel=1e-12)
    assert np.allclose(class_coefficients(_state(s=0.0), 8, 1.0, W_G)[0], 1.7)
    assert np.allclose(class_coefficients(_state(s=1.0), 8, 1.0, W_G)[0], 4.72)
    # the ContactLaw's own properties are accepted as they come
    law = PAPER_CONTACTS
    st = ContactState(np.zeros(1), np.array([0.5]), np.array([law.film(0.5)]),
                      np.array([0.2]), np.array([0.1]))
    kk, _ = class_coefficients({k2: v[0] for k2, v in law.properties(st).items()}, 8, 1.0, W_G)
    assert kk[0] == pytest.approx(0.8 * law.solid_stiffness + 0.2 * kk[-1])   # s C = 0.8
    for bad in (_state(s=1.2), _state(k=-1.0), _state(eta=np.nan)):
        with pytest.raises(ValueError):
            class_coefficients(bad, 8, 1.0, W_G)
    with pytest.raises(ValueError, match="ContactLaw.properties"):
        class_coefficients({"stiffness": 1.0}, 8, 1.0, W_G)


def test_pencil_is_the_linear_response_when_every_contact_is_dry():
    pk = lattice(3, 3, 3, overlap=3e-9, wall_overlap=2e-9, jitter=1e-6, seed=5)
    model = HumidDEM(pk, n_classes=4)
    lr = linear_response(pk, damping="none")
    K = model.K
    assert len(K) == 4
    assert abs(sum(K) - lr.K0).max() <= 1e-12 * abs(lr.K0).max()
    w = 2 * np.pi * np.array([3e3, 2e4, 6e4 + 500j])
    # κ = 1, η = 0, S = 1: Hertz–Mindlin as is, undamped: the plain linear response
    dry = _state(s=0.0, k=1.0, eta=0.0)
    np.testing.assert_allclose(model.direct(dry, w, scale=1.0), lr.direct(w)["total"],
                               rtol=1e-10)
    # a uniform stiffness factor S scales every frequency by √S
    m1 = model.direct(_state(s=0.0, k=1.0, eta=0.0), w, scale=4.0)
    np.testing.assert_allclose(m1, lr.direct(w / 2)["total"], rtol=1e-6)
    with pytest.raises(ValueError, match="build"):
        model.medium(dry)


@pytest.fixture(scope="module")
def cup500():
    scene = GloveBoxScene()
    return scene, glovebox_model(scene, packing=committed_packing("cup500"))


def test_one_basis_for_every_epoch(cup500):
    scene, model = cup500
    # the fit: the first dry state's |M̃| peaks at 2.0 kHz (its direct solves say so)
    f = np.geomspace(1850.0, 2160.0, 11)
    dry = np.abs(model.direct(scene.contacts("cup", 0.0), 2 * np.pi * f))
    assert f[np.argmax(dry)] == pytest.approx(2000.0, rel=0.01)
    # built once, checked at the end of each stage (stored), and right here at other epochs
    assert len(model.info["check"]) == 5 and model.check_error < 0.2   # 0.097 at the final dry
    w = 2 * np.pi * np.array([700.0, 1900.0, 3000.0, 5200.0])
    # (the drying states, with their sharp solid contacts, are the hardest: 4.3e-2 at 110 h)
    for cav, h, tol in (("cup", 39.0, 2e-3), ("bar", 88.0, 2e-3), ("cup", 95.0, 2e-3),
                        ("bar", 110.0, 0.1)):
        st = scene.contacts(cav, h * HOUR)
        ref = model.direct(st, w)
        assert np.max(np.abs(model.reduced(st, w) - ref)) < tol * np.max(np.abs(ref)), (cav, h)


def test_epoch_medium(cup500):
    scene, model = cup500
    med = model.medium(scene.contacts("cup", 95 * HOUR))
    assert med.static_mass == pytest.approx(model.packing.total_mass, rel=1e-15)
    assert med.effective_mass(0.0) == pytest.approx(med.static_mass, rel=1e-12)
    w = 2 * np.pi * np.linspace(200.0, 12000.0, 90)
    first = med.effective_mass(w[:40])          # dense solves
    many = med.effective_mass(w)                # then pole–residue form
    np.testing.assert_allclose(many[:40], first, rtol=1e-8)
    assert np.all(w * many.imag >= -1e-9 * np.abs(many))    # passive: ωM₂ ≥ 0
    z = 2 * np.pi * (3000.0 + 40.0j)                         # the ring-down contour
    assert med.effective_mass(-np.conj(z)) == pytest.approx(np.conj(med.effective_mass(z)),
                                                            rel=3e-9)
    # the humid 90 % contacts damp far more than the first dry ones
    dry = model.medium(scene.contacts("cup", 3 * HOUR)).effective_mass(w[::3])
    assert np.max(np.abs(many)) < 0.8 * np.max(np.abs(dry))
