"""The DEM packing in the glove box (§`sec:granmdehum`): the humidity contact law of
:mod:`analysis.humidity` on the linearised contacts, and one reduced basis for every epoch.

**Contact classes.** The packing's contacts (grain pairs and wall contacts together) are split
into `n_classes` classes of equal size by a seeded random permutation. A state of the contact
law (:meth:`analysis.humidity.ContactLaw.properties`: solid fraction s, stiffness κ = k/k₀ and
loss η of the humid contacts, κ_s and η_s of the solid ones) makes class c solid for c < ⌊sC⌋,
humid for c > ⌊sC⌋, and class ⌊sC⌋ a mix with solid share sC − ⌊sC⌋ (its stiffness and
dashpot the share-weighted means): the solid share of class c is clip(sC − c, 0, 1), so the
pencil moves continuously with s and the solid contacts of an earlier state stay solid.

**One contact.** Its Hertz–Mindlin stiffnesses (normal and tangential, at the static overlap)
are multiplied by S κ, with a Kelvin–Voigt dashpot S κ η/ω_ref(κ) in parallel: with e^(−iωt)
its complex stiffness is S κ (1 − iω η/ω_ref(κ)), the loss tangent η at
ω_ref(κ) = ω_g √κ, the frequency at which a network of such contacts resonates. This is the
meaning the continuum gives the same numbers (:func:`analysis.models.humid_granular_column`:
V = V₀√κ, modulus factor 1 − iω tanδ/ω_ref, ω_ref = 2πV/4L). ω_g = 2π × 2.0 kHz
(:data:`analysis.paper.DRY_F_G_HZ`).

**Fitted**: one number per packing, the stiffness scale S, set so that the first dry state's
f_g — the peak of |M̃| over the cup sweep's 500 Hz–8 kHz — is 2.0 kHz: the role of the
continuum's V₀. (The peak, not the strongest pole of the continuation: a packing of a few
hundred grains has several modes of similar weight under its main resonance, and which pole
is strongest jumps from one S to the next; the peak moves as √S.) A uniform factor on every
stiffness scales every frequency by √S. Everything else follows from the contact law.

**Pencil** (Eqs. `EoM2`, `EoM3`, `netforce`): A(ω; p) = −ω²M − iωB_air + Σ_c (k_c − iω b_c) K_c,
with K_c the Hertz–Mindlin stiffness of class c (:meth:`LinearResponse.stiffness_by_class`),
k_c and b_c (:func:`class_coefficients`) the only things an epoch changes: affine in 2C real
numbers. M̃ = M_a + ω² bᵀA⁻¹b (momentum form) plus the rattlers.

**Reduced basis.** From the contact histories the campaign visits (cup and bar cavity), the
first dry state and then the states farthest from those already chosen (in the logarithms of
k_c, b_c) are the training states; at each, shift-invert Arnoldi (:class:`ReducedModel`'s) at
shifts log-spaced over the band gives Krylov vectors of A(ω; p)⁻¹ b. Their real and imaginary
parts, orthonormalised with the rigid translation 1, form one real basis V; each class is
projected once (Vᵀ K_c V). An epoch's medium is then an r × r pencil — symmetric real
matrices, so M̃(−ω*) = M̃*(ω), passivity and stability hold for it exactly — evaluated by
dense solves, or in pole–residue form once many frequencies are asked for. The next states
farthest from the training set are checked against direct sparse solves (:meth:`HumidDEM.check`),
and the error is logged and kept (`check_error`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path

import numpy as np

from analysis.paper import DRY_F_G_HZ
from simulators.dem.blas_threads import single_thread_blas
from simulators.dem.medium import cache_dir, default_packing
from simulators.dem.packing import Packing
from simulators.dem.reduced_model import ReducedModel, orth_extend
from simulators.dem.response_cache import linear_response, packing_key
from simulators.glovebox import HOUR
from simulators.media import Medium

__all__ = ["HumidDEM", "HumidDEMMedium", "contact_classes", "class_coefficients",
           "glovebox_model", "N_CLASSES"]

log = logging.getLogger(__name__)

#: Contact classes: the solid fraction's resolution (one class mixes).
N_CLASSES = 8
#: Training states of the reduced basis; by default the `N_CHECK` next farthest states are
#: checked against direct solves at `CHECK_POINTS` frequencies.
N_TRAIN, N_CHECK, CHECK_POINTS = 6, 3, 5
#: Shifts per training state (log-spaced over `BAND_HZ`) and Arnoldi steps per shift.
N_SHIFTS, ARNOLDI_STEPS = 3, 12
#: Band of the basis (Hz): the cup sweep, the bar scan, and the ring-down contour up to the
#: scope's Nyquist frequency (25.6 kHz sampling).
BAND_HZ = (400.0, 9000.0)
#: Band and points on which f_g is found for the fit of S (the campaign's cup sweep).
FIT_BAND_HZ, FIT_POINTS = (500.0, 8000.0), 400
#: Scalar solves per medium before it switches to pole–residue form (one 2r eigenproblem).
_SOLVES_BEFORE_MODAL = 64
_VERSION = 1


def contact_classes(n_pairs, n_walls, n_classes=N_CLASSES, seed=0):
    """Class (0 … n_classes − 1) of every pair and wall contact: a seeded random partition
    of all contacts into classes of equal size (± 1)."""
    n_pairs, n_walls, n_classes = int(n_pairs), int(n_walls), int(n_classes)
    total = n_pairs + n_walls
    if n_classes < 1 or total < n_classes:
        raise ValueError(f"`n_classes` must lie in [1, {total}] (the contacts), got {n_classes}.")
    rank = np.random.default_rng(seed).permutation(total)
    cls = rank * n_classes // total
    return cls[:n_pairs], cls[n_pairs:]


def class_coefficients(contacts, n_classes, scale, omega_ref):
    """(k, b) of each class for one contact state: A = … + Σ_c (k_c − iω b_c) K_c.

    `contacts` is :meth:`analysis.humidity.ContactLaw.properties` at one time; k_c = S κ and
    b_c = S κ η/(ω_ref √κ) (s) for humid and solid contacts, mixed in class ⌊sC⌋.
    """
    try:
        s, kh, eh, ks, es = (float(np.asarray(contacts[key])) for key in (
            "solid_fraction", "stiffness", "loss", "solid_stiffness", "solid_loss"))
    except (KeyError, TypeError) as exc:
        raise ValueError(f"`contacts` must be ContactLaw.properties of one state: {exc}") from None
    if not 0 <= s <= 1:
        raise ValueError(f"`solid_fraction` must lie in [0, 1], got {s!r}.")
    for name, v, low in (("stiffness", kh, 0), ("solid_stiffness", ks, 0)):
        if not (np.isfinite(v) and v > low):
            raise ValueError(f"`{name}` must be > 0, got {v!r}.")
    for name, v in (("loss", eh), ("solid_loss", es)):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"`{name}` must be >= 0, got {v!r}.")
    share = np.clip(s * n_classes - np.arange(n_classes), 0.0, 1.0)
    bh, bs = np.sqrt(kh) * eh / omega_ref, np.sqrt(ks) * es / omega_ref
    return scale * ((1 - share) * kh + share * ks), scale * ((1 - share) * bh + share * bs)


class _State:
    """One state's full pencil, shaped for `ReducedModel._arnoldi` (factor, M, Bc, Bd, b)."""

    def __init__(self, model, k, b):
        s = model.system
        self.system, self.n_dof, self.M, self.Bd, self.b = s, s.n_dof, s.M, s.Bd, s.b
        self.K0 = sum(kc * Kc for kc, Kc in zip(k, model.K, strict=True))
        self.Bc = sum(bc * Kc for bc, Kc in zip(b, model.K, strict=True))

    def matrix(self, omega):
        return (self.K0 - 1j * omega * (self.Bc + self.Bd) - omega**2 * self.M).tocsc()

    def factor(self, omega):
        return self.system.factor(omega, matrix=self.matrix(omega))


class _Pencil:
    """The reduced pencil of one state: K_r − iω B_r − ω² M_r, size r."""

    def __init__(self, rom, k, b):
        self.rom = rom
        self.K = np.tensordot(k, rom["Kc"], axes=1)
        self.B = rom["Bd"] + np.tensordot(b, rom["Kc"], axes=1)
        self.solves = 0
        self.modal = None

    def _modes(self):
        if self.modal is None:
            r = self.K.shape[0]
            Minv = np.linalg.inv(self.rom["M"])
            Z, eye = np.zeros((r, r)), np.eye(r)
            Amat = np.block([[Z, eye], [-Minv @ self.K, -Minv @ self.B]])
            F = np.concatenate([np.zeros(r), Minv @ self.rom["b"]])
            with single_thread_blas():
                lam, X = np.linalg.eig(Amat)
                c = np.linalg.solve(X, F)
            self.modal = (lam, c * (self.rom["b"] @ X[:r]))
        return self.modal

    def response(self, omega):
        """ω² bᵀ A⁻¹ b of the reduced pencil (the active grains' M̃ minus their mass)."""
        om = np.asarray(omega, complex).ravel()
        if self.modal is None and self.solves + om.size <= _SOLVES_BEFORE_MODAL:
            self.solves += om.size
            br = self.rom["b"].astype(complex)
            with single_thread_blas():
                y = [np.linalg.solve(self.K - 1j * w * self.B - w**2 * self.rom["M"], br)
                     for w in om]
            return om**2 * (np.array(y) @ self.rom["b"]) if om.size else np.zeros(0, complex)
        lam, res = self._modes()
        return om**2 * ((1.0 / (-1j * om[:, None] - lam[None, :])) @ res)


class HumidDEM:
    """A packing whose contacts follow the humidity law: the parametric pencil and its basis.

    Parameters
    ----------
    packing : Packing
    n_classes : int
        Contact classes (:func:`contact_classes`).
    seed : int
        Seed of the partition into classes.
    dry_f_g_hz : float
        f_g of the first dry state, the target of the fitted stiffness scale S, and ω_g/2π.
    band_hz : (float, float)
        Band of the reduced basis.
    shifts, steps : int
        Shifts per training state (log-spaced over the band) and Arnoldi steps per shift.
    **params
        `ResponseParams` of the linearisation other than damping (``sliding``, ``air``, ...);
        the contacts' damping is the law's.
    """

    def __init__(self, packing, *, n_classes=N_CLASSES, seed=0, dry_f_g_hz=DRY_F_G_HZ,
                 band_hz=BAND_HZ, shifts=N_SHIFTS, steps=ARNOLDI_STEPS, **params):
        if not isinstance(packing, Packing):
            raise ValueError(f"`packing` must be a Packing, got {type(packing).__name__}.")
        if "damping" in params:
            raise ValueError("HumidDEM sets the contacts' damping itself (the humidity law).")
        lo, hi = (float(x) for x in band_hz)
        if not (0 < lo < hi and np.isfinite(hi)):
            raise ValueError(f"`band_hz` must be two increasing positive numbers, got {band_hz!r}")
        if not (np.isfinite(dry_f_g_hz) and dry_f_g_hz > 0):
            raise ValueError(f"`dry_f_g_hz` must be > 0, got {dry_f_g_hz!r}.")
        self.packing = packing
        self.n_classes, self.seed = int(n_classes), int(seed)
        self.dry_f_g_hz, self.band_hz = float(dry_f_g_hz), (lo, hi)
        self.omega_ref = 2 * np.pi * self.dry_f_g_hz
        self.design = {"shifts": int(shifts), "steps": int(steps)}
        if min(self.design.values()) < 1:
            raise ValueError(f"`shifts` and `steps` must be >= 1, got {self.design}.")
        self.system = linear_response(packing, damping="none", **params)
        self.pair_class, self.wall_class = contact_classes(*self.system.n_contacts,
                                                           self.n_classes, self.seed)
        self.K = self.system.stiffness_by_class(self.pair_class, self.wall_class,
                                                self.n_classes)
        self.static_mass = float(packing.total_mass)
        self.scale = None
        self.rom = None
        self.check_error = None
        self.info = {}

    # ---------------------------------------------------------------- the full pencil
    def coefficients(self, contacts, scale=None):
        """(k_c, b_c) of the state `contacts` (:func:`class_coefficients` with this S)."""
        scale = self.scale if scale is None else scale
        if scale is None:
            raise ValueError("the stiffness scale is not fitted yet: call `build` first.")
        return class_coefficients(contacts, self.n_classes, scale, self.omega_ref)

    def direct(self, contacts, omega, *, scale=None):
        """M̃(ω) of the state `contacts` by sparse direct solves (the reference)."""
        state = _State(self, *self.coefficients(contacts, scale))
        om = np.atleast_1d(np.asarray(omega, complex)).ravel()
        out = np.empty(om.shape, complex)
        for i, w in enumerate(om):
            if w == 0:
                out[i] = self.system.active_mass
                continue
            x = state.factor(w).solve(state.b.astype(complex))
            out[i] = self.system.active_mass + w**2 * (state.b @ x)
        return out + self.system._rattlers(om)

    # ---------------------------------------------------------------- the reduced model
    def reduced(self, contacts, omega, *, scale=None):
        """M̃(ω) of the state `contacts` from the reduced basis."""
        return self._evaluate(_Pencil(self.rom, *self.coefficients(contacts, scale)), omega)

    def _evaluate(self, pencil, omega):
        om = np.atleast_1d(np.asarray(omega, complex)).ravel()
        out = self.system.active_mass + pencil.response(om) + self.system._rattlers(om)
        return np.where(om == 0, self.static_mass, out)

    def medium(self, contacts):
        """The rig medium of the state `contacts` (cheap: its pencil is formed on first use)."""
        return HumidDEMMedium(self, contacts)

    def build(self, states, *, check=None, n_train=N_TRAIN, disk_cache=True):
        """Fit S, build the basis over `states` and check it (or read all that from disk).

        `states` are contact states (``ContactLaw.properties`` dicts) the campaign visits,
        the first dry state first; `check` the states checked against direct solves
        (default: the first and the `N_CHECK` next farthest from the training states).
        """
        states = [dict(s) for s in states]
        if len(states) < 1:
            raise ValueError("`states` is empty.")
        if int(n_train) < 1:
            raise ValueError(f"`n_train` must be >= 1, got {n_train!r}.")
        check = None if check is None else [dict(s) for s in check]
        path = cache_dir() / f"humid_{self._key(states + (check or []), n_train)}.npz"
        if disk_cache and path.exists():
            try:
                with np.load(path) as z:
                    self._load(dict(z))
                log.info("humid DEM model (cached): %s", self.summary())
                return self
            except (OSError, ValueError, KeyError):
                pass
        t0 = time.perf_counter()
        n = self.packing.n_particles
        log.info("humid DEM model of %d grains (%d DOF, %d contacts in %d classes): fitting "
                 "the stiffness scale", n, self.system.n_dof, sum(self.system.n_contacts),
                 self.n_classes)
        dry = states[0]
        s_est = self._estimate_scale(dry)
        # 2. the training states: the dry one, then each the farthest from those chosen
        order = _farthest([self._features(s) for s in states], n_train + N_CHECK)
        train = order[:n_train]
        if check is None:
            check = [states[i] for i in [0, *order[n_train:]]]
        log.info("humid DEM model: S ≈ %.4g; basis from %d training states x %d shifts",
                 s_est, len(train), self.design["shifts"])
        V = self._basis([states[i] for i in train], s_est, self._shifts())
        self.rom = self._project(V)
        del V
        # 3. S on the reduced model: S ← S (f_dry/f_g)² until f_g = f_dry to 1e-4
        scale = s_est
        for _ in range(8):
            f = self._f_g(self.rom, dry, scale)
            scale *= (self.dry_f_g_hz / f) ** 2
            if abs(f / self.dry_f_g_hz - 1) < 1e-4:
                break
        self.scale = float(scale)
        self.info = {"train": [int(i) for i in train], "scale_estimate": float(s_est),
                     "size": int(self.rom["M"].shape[0]), "build_s": time.perf_counter() - t0}
        # 4. the check against direct solves
        log.info("humid DEM model: basis %d; checking %d states against direct solves",
                 self.info["size"], len(check))
        self.info["check"] = [self.check([st]) for st in check]
        self.check_error = max(self.info["check"], default=float("nan"))
        self.info["total_s"] = time.perf_counter() - t0
        log.info("humid DEM model: %s", self.summary())
        if disk_cache:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(".part.npz")
                np.savez(tmp, **self._arrays())
                tmp.replace(path)
            except OSError:
                pass
        return self

    def check(self, states, freq_hz=None):
        """Max over `states` of max|M̃_reduced − M̃_direct| / max|M̃_direct| (direct sparse
        solves at `freq_hz`, default `CHECK_POINTS` frequencies across the cup sweep's band)."""
        if freq_hz is None:
            freq_hz = np.geomspace(FIT_BAND_HZ[0] * 1.07, FIT_BAND_HZ[1] * 0.93, CHECK_POINTS)
        w = 2 * np.pi * np.asarray(freq_hz, float)
        errs = []
        for st in states:
            ref = self.direct(st, w)
            errs.append(float(np.max(np.abs(self.reduced(st, w) - ref)) / np.max(np.abs(ref))))
        return max(errs)

    def summary(self):
        """One line: the basis, the fit and the check."""
        i = self.info
        return (f"basis r = {i.get('size')} from {len(i.get('train', []))} states; fitted "
                f"stiffness scale S = {self.scale:.4g} (first dry f_g = {self.dry_f_g_hz:g} Hz); "
                f"error against direct solves at {len(i.get('check', []))} states "
                f"{self.check_error:.1e} of max |M̃| (built in {i.get('total_s', 0):.0f} s)")

    # ---------------------------------------------------------------- internals
    def _estimate_scale(self, dry, rounds=4):
        """S from the first dry state alone: a basis of that state at S = λ² (2 shifts over
        the fit band), f_g from it, λ ← λ f_dry/f_g, until f_g is within 5 % of f_dry (the
        reduced model over all states then fits S exactly)."""
        lam = 1.0
        for _ in range(rounds):
            V = self._basis([dry], lam**2, self._shifts(FIT_BAND_HZ, 2), quiet=True)
            f = self._f_g(self._project(V), dry, lam**2)
            lam *= self.dry_f_g_hz / f
            log.info("  stiffness scale estimate %.4g (f_g %.0f Hz)", lam**2, f)
            if abs(f / self.dry_f_g_hz - 1) < 0.05:
                break
        return lam**2

    def _features(self, contacts):
        """Where a state sits for the choice of training states: ln k_c and ln b_c.

        (Spreading the states by ln k_c/η_c instead, so that sharp states lie further apart,
        was tried: better on the 500-grain cup, worse on the 5 000-grain one, README.)"""
        k, b = class_coefficients(contacts, self.n_classes, 1.0, self.omega_ref)
        return np.log(np.maximum(np.concatenate([k, b]), 1e-300))

    def _shifts(self, band=None, n=None):
        lo, hi = self.band_hz if band is None else band
        edges = np.geomspace(lo, hi, (n or self.design["shifts"]) + 1)
        return 2 * np.pi * np.sqrt(edges[:-1] * edges[1:])

    def _basis(self, states, scale, shifts, quiet=False):
        """Orthonormal real basis: 1 and the Arnoldi vectors at every (state, shift)."""
        s = self.system
        V = (s.one / np.linalg.norm(s.one))[:, None]
        for j, st in enumerate(states):
            state = _State(self, *self.coefficients(st, scale))
            for w in shifts:
                sh = complex(w) * (1 + 0.05j)      # a little above the axis (cf. ReducedModel)
                X = ReducedModel._arnoldi(state, sh, self.design["steps"], False)
                V = orth_extend(V, np.hstack([X.real, X.imag]), block=False)
            if not quiet:
                log.info("  state %d/%d: basis %d", j + 1, len(states), V.shape[1])
        return V

    def _project(self, V, previous=None):
        """Vᵀ K_c V, Vᵀ M V, Vᵀ B_air V, Vᵀ b; with the model of V's first columns
        (`previous`), only the new blocks are computed (the matrices are symmetric)."""
        s = self.system
        r0 = 0 if previous is None else previous["M"].shape[0]
        Vn = V[:, r0:]

        def block(A, old):
            AVn = A @ Vn
            new = Vn.T @ AVn
            if r0:
                off = V[:, :r0].T @ AVn
                new = np.block([[old, off], [off.T, new]])
            return 0.5 * (new + new.T)

        prev = previous or {"Kc": [None] * len(self.K), "M": None, "Bd": None}
        with single_thread_blas():
            Kc = np.array([block(K, old) for K, old in zip(self.K, prev["Kc"], strict=True)])
            return {"Kc": Kc, "M": block(s.M, prev["M"]), "Bd": block(s.Bd, prev["Bd"]),
                    "b": V.T @ s.b}

    def _f_g(self, rom, contacts, scale):
        """f of the peak of |M̃| over the fit band (parabola through the top three of
        `FIT_POINTS` log-spaced samples)."""
        f = np.geomspace(*FIT_BAND_HZ, FIT_POINTS)
        pencil = _Pencil(rom, *self.coefficients(contacts, scale))
        a = np.abs(self._evaluate(pencil, 2 * np.pi * f))
        k = int(np.clip(np.argmax(a), 1, f.size - 2))
        y, x = np.log(a[k - 1:k + 2]), np.log(f[k - 1:k + 2])
        den = y[0] - 2 * y[1] + y[2]
        step = 0.5 * (y[0] - y[2]) / den if den < 0 else 0.0
        return float(np.exp(x[1] + np.clip(step, -1, 1) * (x[2] - x[1])))

    def _key(self, states, n_train):
        props = np.array([[float(np.asarray(s[k])) for k in sorted(s)] for s in states])
        blob = json.dumps({"packing": packing_key(self.packing),
                           "params": self.system.params.__dict__, "classes": self.n_classes,
                           "seed": self.seed, "f_dry": self.dry_f_g_hz, "band": self.band_hz,
                           "design": [n_train, N_CHECK, CHECK_POINTS, self.design, FIT_POINTS],
                           "states": hashlib.sha256(np.round(props, 12).tobytes()).hexdigest(),
                           "v": _VERSION}, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]

    def _arrays(self):
        return {**self.rom, "scale": np.float64(self.scale),
                "check_error": np.float64(self.check_error),
                "info": np.array(json.dumps(self.info))}

    def _load(self, z):
        self.rom = {k: np.asarray(z[k]) for k in ("Kc", "M", "Bd", "b")}
        if self.rom["Kc"].shape[0] != self.n_classes:
            raise ValueError("cached model has other classes")
        self.scale = float(z["scale"])
        self.check_error = float(z["check_error"])
        self.info = json.loads(str(z["info"]))

    def __repr__(self):
        return (f"<HumidDEM {self.packing.n_particles} grains, {self.n_classes} classes, "
                f"S={self.scale}, r={self.info.get('size')}, check error {self.check_error}>")


def _farthest(points, n):
    """Indices of `n` points: the first, then each the farthest from those chosen."""
    P = np.asarray(points, float)
    chosen = [0]
    d = np.linalg.norm(P - P[0], axis=1)
    while len(chosen) < min(n, len(P)):
        k = int(np.argmax(d))
        if d[k] == 0:
            break
        chosen.append(k)
        d = np.minimum(d, np.linalg.norm(P - P[k], axis=1))
    return chosen


class HumidDEMMedium(Medium):
    """The rig medium of one contact state of a :class:`HumidDEM` (M̃ from its basis)."""

    name = "granular-dem-humid"

    def __init__(self, model, contacts):
        super().__init__()
        if model.rom is None:
            raise ValueError("the HumidDEM model has no basis yet: call `build` first.")
        self.model = model
        self.contacts = {k: float(np.asarray(v)) for k, v in contacts.items()}
        self.coefficients = model.coefficients(self.contacts)
        self.static_mass = model.static_mass
        self.params = {"stiffness_scale": model.scale, "n_classes": model.n_classes,
                       "grains": model.packing.n_particles}
        self._pencil = None

    def _effective_mass(self, omega):
        if self._pencil is None:
            self._pencil = _Pencil(self.model.rom, *self.coefficients)
        return self.model._evaluate(self._pencil, omega)


#: The glove box's contact states offered to the basis: one every 30 min of each cavity.
_STATE_STEP_S = 1800.0


def glovebox_model(scene, *, packing=None, seed=0, **params):
    """The :class:`HumidDEM` of a glove-box scene (:class:`simulators.glovebox.GloveBoxScene`):
    `packing` (a Packing or an .h5 file; default the cached 5 000-grain cup,
    :func:`simulators.dem.medium.default_packing`) with its basis over the states of both
    cavities' contact histories."""
    if packing is None:
        packing = default_packing(seed=seed)
    elif isinstance(packing, str | Path):
        path = Path(packing)
        if not path.is_file():
            raise ValueError(f"`packing`: no such file {str(path)!r}.")
        packing = Packing.load(path)
    model = HumidDEM(packing, **params)
    t = np.arange(0.0, scene.duration_s, _STATE_STEP_S)
    states = [scene.contacts("cup", 0.0)]
    states += [scene.contacts(c, ti) for c in ("cup", "bar") for ti in t]
    # checked at the end of every stage of the schedule (just before each swap, and the
    # box's last hour), in the cup: the equilibrated epochs
    ends = [t_s for t_s, _ in scene.box.schedule[1:]] + [scene.duration_s - 6 * HOUR]
    return model.build(states, check=[scene.contacts("cup", t_s - 0.1 * HOUR) for t_s in ends])
