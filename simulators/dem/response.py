"""Linear response of a static packing: the dynamic effective mass M̃(ω) of the DEM cup.

The packing (a `Packing`) is linearised about its static state, paper Eqs. `EoM2` and `EoM3`:
every grain has three translations u and three rotations θ, every contact a 3 × 3 stiffness
tensor K = k_n n n + k_t (I − n n), Eq. `sphpart`, acting on the relative displacement of the
two contact points, u_j + θ_j × d_ji − u_i − θ_i × d_ij, with lever arms d to the contact point.
Wall contacts tie a grain to the cup's prescribed displacement W. With time dependence
e^(−iωt) (x(t) = Re[X e^(−iωt)], velocity −iωX) the equations read

    A(ω) q = f(W),   A(ω) = K(ω) − iω B − ω² M,

with K(ω) = K⁰ − iω B_contact (Eq. `fdep`) or, with a relaxation time, Eq. `relaxtime`.
Writing q = 1W + v, where 1 is the rigid translation along the shaking direction e, every
contact term annihilates 1 and the system becomes A(ω) v = ω² M 1 W: the static limit
(Eq. `zero`) is exact by construction and the effective mass, Eq. `netforce`, is

    M̃(ω) = M₀ + ω² bᵀ A(ω)⁻¹ b,   b = M 1   (momentum form)
          = Σ_walls c_g(ω)ᵀ A(ω)⁻¹ b           (wall-force form, c_g = Σ B'ᵀ K_w e),

the two being equal (Newton's third law): the identity is a test. The wall-force form splits
M̃ between the bottom and the side walls (Fig. `simulations`), and a "drag" part carries the
global damping force (K_iw = −iω B_w for every grain, §`sec:simulations`).

Solvers: `method="direct"` factorises A(ω) (scipy.sparse.linalg.splu) at each ω — the
reference; `method="rom"` builds a reduced-order model by rational Krylov projection (moment
matching at a few complex shifts chosen greedily across the band, a real orthonormal basis that
contains the rigid translation 1): the reduced pencil keeps the symmetry M̃(−ω*) = M̃*(ω),
passivity and stability of the full one, and is evaluated in pole–residue form (Eq. `normal`).

Rattlers and floppy modes: grains with no contact are taken out of the matrices and added in
closed form (m b/(b − iωm), b their drag coefficient); rotations that no contact couples are
dropped (frictionless packings); every remaining grain feels the Stokes drag of air moving with
the cup (6πηr, 8πηr³ with η = 1.8e-5 Pa s), which makes A(ω) non-singular at every real ω ≠ 0
and leaves the ω → 0 limit exactly M₀. Contacts at the Coulomb limit stick (small-amplitude
acoustics: Mindlin–Deresiewicz) unless ``sliding="slip"``, which drops their tangential
stiffness and damping.

Not linearised (known differences from the time-domain engine): the engine's rolling resistance
(a Coulomb-capped torque), the change of a stuck Mindlin force k_t(δ) ξ₀ with the overlap
(normal–tangential coupling of relative size F_t/(3F_n) ≤ μ/3) and the rotation of ξ₀ with the
contact normal. Frictionless packings have none of these, so the time-domain check
(`simulators.dem.time_domain`) uses one, with ``air=False, geometric=True`` to match the engine
(which has no air drag and does have the static forces' geometric stiffness).
"""

from __future__ import annotations

import hashlib
import math
import time
from collections import OrderedDict
from dataclasses import asdict, dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["ResponseParams", "LinearResponse", "ReducedModel", "effective_mass",
           "linear_response", "AIR_VISCOSITY"]

AIR_VISCOSITY = 1.8e-5
"""Dynamic viscosity of air (Pa s) for the default Stokes-drag regularisation."""

ROM_TOL = 1e-9
"""Default stopping tolerance of the greedy rational Krylov model (relative change)."""

_DAMPING = ("local", "global", "both", "none")


# ---------------------------------------------------------------- BLAS threads
_BLAS = None


def _blas_thread_setters():
    """(get, set) pairs of the OpenBLAS libraries loaded in this process (numpy's, scipy's)."""
    global _BLAS
    if _BLAS is not None:
        return _BLAS
    import ctypes

    found = []
    try:
        with open("/proc/self/maps") as fh:
            paths = {ln.split()[-1] for ln in fh if "openblas" in ln.lower() and "/" in ln}
    except OSError:
        paths = set()
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for suffix in ("", "64_"):
            for stem in ("openblas", "scipy_openblas"):
                g = getattr(lib, f"{stem}_get_num_threads{suffix}", None)
                st = getattr(lib, f"{stem}_set_num_threads{suffix}", None)
                if g is not None and st is not None:
                    found.append((g, st))
    _BLAS = found
    return found


class _single_thread_blas:
    """Run SuperLU with one BLAS thread: its small supernodal BLAS calls slow down by 10–50×
    when OpenBLAS threads spin on a shared machine (measured: 0.5 s vs 20–45 s)."""

    def __enter__(self):
        self.saved = []
        for g, st in _blas_thread_setters():
            try:
                self.saved.append((st, int(g())))
                st(1)
            except Exception:  # pragma: no cover - foreign library
                pass
        return self

    def __exit__(self, *exc):
        for st, n in self.saved:
            st(n)
        return False


# ---------------------------------------------------------------- contact formulas
# One copy of each formula: analysis.contacts (E*, G*, R*, 2E*√(R*δ), 8G*√(R*δ)).
def _radius(r1, r2=None):
    from analysis.contacts import effective_radius

    if np.size(r1) == 0:
        return np.zeros(0)
    return np.asarray(effective_radius(r1, r2), float).reshape(np.shape(r1))


def _hertz_tangent(young_eff, radius_eff, overlap):
    from analysis.contacts import hertz_tangent_stiffness

    if np.size(overlap) == 0:
        return np.zeros(0)
    return np.asarray(hertz_tangent_stiffness(overlap, young_eff, radius_eff), float).reshape(-1)


def _mindlin(shear_eff, radius_eff, overlap):
    from analysis.contacts import mindlin_stiffness

    if np.size(overlap) == 0:
        return np.zeros(0)
    return np.asarray(mindlin_stiffness(overlap, shear_eff, radius_eff), float).reshape(-1)


def _restitution_beta(e):
    from simulators.dem import contact_law

    return float(contact_law.damping_from_restitution(e))


# ---------------------------------------------------------------- parameters
@dataclass(frozen=True)
class ResponseParams:
    """Parameters of the linearised equations of motion (all SI).

    Parameters
    ----------
    damping : {"local", "global", "both", "none"}
        Local contact damping (per contact, normal and tangential), global damping (every grain
        dragged relative to the walls, K_iw = −iωB_w), both, or neither (air drag only).
    restitution : float
        Sets the local normal damping η_n = β √(m* k_n) with β from the restitution coefficient
        of a Hertz collision (as the time-domain engine does), unless `beta` is given.
    beta : float or None
        Explicit local damping ratio β of η_n = β √(m* k_n).
    tangential_damping : float
        γ_t of η_t = γ_t η_n.
    drag_rate : float
        Global damping rate (1/s): B_w = drag_rate · m for translations and drag_rate · I for
        rotations.
    air : bool
        Stokes drag of air moving with the cup on every grain (the regularisation of rattlers
        and floppy modes).
    relaxation_time, relaxation_strength : float
        Eq. `relaxtime`: K(ω) = K⁰ [1 + s (−iωτ)/(1 − iωτ)] on every contact (K^∞ = (1 + s) K⁰).
    sliding : {"stick", "slip"}
        Contacts flagged at the Coulomb limit keep their Mindlin stiffness and damping
        ("stick", the default) or lose them ("slip"). A contact at the limit sticks on load
        reversal (Mindlin–Deresiewicz: the incremental stiffness on unloading is k_t), so
        under a steady small oscillation it slides at most for the first quarter cycle and
        then sticks — as in the time-domain engine, whose capped spring unloads elastically.
        "slip" is the bound for contacts that keep sliding; it leaves soft, lightly damped
        modes (on the 5 000-grain cup, 8 % of the pair contacts: sharp peaks in M₂ from 40 Hz).
    geometric : bool
        Add the geometric stiffness of the static normal forces, −(F_n/ℓ)(I − n n) on the
        centre–centre displacement of every pair (ℓ the centre distance).
    direction : tuple
        Direction of the cup's motion W (unit vector; vertical shaking by default).
    """

    damping: str = "local"
    restitution: float = 0.5
    beta: float | None = None
    tangential_damping: float = 1.0
    drag_rate: float = 2000.0
    air: bool = True
    air_viscosity: float = AIR_VISCOSITY
    relaxation_time: float = 0.0
    relaxation_strength: float = 0.0
    sliding: str = "stick"
    geometric: bool = False
    direction: tuple = (0.0, 0.0, 1.0)

    def __post_init__(self):
        if self.damping not in _DAMPING:
            raise ValueError(f"`damping` must be one of {_DAMPING}, got {self.damping!r}")
        if self.sliding not in ("slip", "stick"):
            raise ValueError(f"`sliding` must be 'slip' or 'stick', got {self.sliding!r}")
        if self.beta is None and not 0.0 < self.restitution <= 1.0:
            raise ValueError(f"`restitution` must lie in (0, 1], got {self.restitution}")
        for name in ("tangential_damping", "drag_rate", "air_viscosity", "relaxation_time",
                     "relaxation_strength"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"`{name}` must be finite and non-negative, got {v}")
        if self.beta is not None and not (np.isfinite(self.beta) and self.beta >= 0):
            raise ValueError(f"`beta` must be finite and non-negative, got {self.beta}")
        d = np.asarray(self.direction, float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
            raise ValueError(f"`direction` must be a non-zero 3-vector, got {self.direction!r}")
        object.__setattr__(self, "direction", tuple(float(x) for x in d / np.linalg.norm(d)))
        if self.relaxation_strength > 0 and self.relaxation_time <= 0:
            raise ValueError("`relaxation_time` must be positive when `relaxation_strength` > 0")

    @property
    def local(self):
        return self.damping in ("local", "both")

    @property
    def global_(self):
        return self.damping in ("global", "both")

    @property
    def relax(self):
        return self.relaxation_strength > 0 and self.relaxation_time > 0


# ---------------------------------------------------------------- geometry helpers
def _skew(d):
    """[d]× for an (m, 3) array: [d]× x = d × x."""
    z = np.zeros(len(d))
    return np.stack([np.stack([z, -d[:, 2], d[:, 1]], -1),
                     np.stack([d[:, 2], z, -d[:, 0]], -1),
                     np.stack([-d[:, 1], d[:, 0], z], -1)], 1)


def _element(Bmat, n, wn, wt):
    """Bᵀ (w_n n n + w_t (I − n n)) B for stacked (m, 3, k) operators B."""
    Bn = np.einsum("ma,mak->mk", n, Bmat)
    BtB = np.einsum("mak,mal->mkl", Bmat, Bmat)
    BnBn = Bn[:, :, None] * Bn[:, None, :]
    return wn[:, None, None] * BnBn + wt[:, None, None] * (BtB - BnBn)


# ---------------------------------------------------------------- the linear system
class LinearResponse:
    """The linearised packing: sparse M, K, B, wall outputs, direct solves and reduced models.

    Build with `linear_response(packing, **params)` (cached). A(ω) = Σ_k φ_k(ω) A_k with
    φ ∈ {1, −iω, −ω², relax(ω)}; outputs M̃_g(ω) = Σ_k ψ_k(ω) ℓ_{g,k}ᵀ A(ω)⁻¹ b with
    ψ ∈ {1, −iω, relax(ω)}.
    """

    def __init__(self, packing, params: ResponseParams):
        self.packing = packing
        self.params = params
        self._build()
        self._roms = []

    # ------------------------------------------------------------ assembly
    def _build(self):
        p = self.params
        pk = self.packing
        n = pk.n_particles
        if n == 0:
            raise ValueError("`packing` has no grains")
        e = np.asarray(p.direction)
        mat = pk.material
        wmat = pk.wall_material or {}
        from analysis.contacts import effective_shear, effective_young

        E, nu = float(mat["young"]), float(mat["poisson"])
        mu = float(mat.get("friction", 0.0))
        Ew = float(wmat.get("young", E) if wmat.get("young") is not None else np.inf)
        nuw = float(wmat.get("poisson", nu))
        muw = float(wmat.get("friction", mu))
        E_pp = float(effective_young(E, nu, E, nu))
        G_pp = float(effective_shear(E, nu, E, nu))
        E_pw = float(effective_young(E, nu, Ew, nuw))
        G_pw = float(effective_shear(E, nu, Ew, nuw))
        if p.local:
            beta = p.beta if p.beta is not None else _restitution_beta(p.restitution)
        else:
            beta = 0.0
        self.beta_local = beta
        r, m, inertia = pk.radii, pk.masses, pk.inertia
        pos = pk.positions

        # pairs
        c = pk.contacts
        i, j = c.pairs[:, 0], c.pairs[:, 1]
        nrm = c.normals
        dl = c.overlaps
        Rs = _radius(r[i], r[j])
        kn = _hertz_tangent(E_pp, Rs, dl)
        kt = _mindlin(G_pp, Rs, dl) if mu > 0 else np.zeros(len(c))
        if p.sliding == "slip":
            kt = np.where(c.sliding, 0.0, kt)
        ms = m[i] * m[j] / (m[i] + m[j])
        cn = beta * np.sqrt(ms * kn)
        ct = p.tangential_damping * beta * np.sqrt(ms * kn) * (kt > 0)
        d_ij = (r[i] - dl / 2)[:, None] * nrm
        d_ji = -(r[j] - dl / 2)[:, None] * nrm
        mp = len(c)
        Bp = np.zeros((mp, 3, 12))
        eye = np.broadcast_to(np.eye(3), (mp, 3, 3))
        Bp[:, :, 0:3] = -eye
        Bp[:, :, 3:6] = _skew(d_ij) / r[i][:, None, None]      # −θ_i × d_ij = [d_ij]× θ_i
        Bp[:, :, 6:9] = eye
        Bp[:, :, 9:12] = -_skew(d_ji) / r[j][:, None, None]    # θ_j × d_ji = −[d_ji]× θ_j
        idx_p = np.concatenate([6 * i[:, None] + np.arange(6), 6 * j[:, None] + np.arange(6)], 1)

        # walls
        w = pk.wall_contacts
        q = w.particle
        wn_ = w.normals
        dw = w.overlaps
        Rw = _radius(r[q])
        kwn = _hertz_tangent(E_pw, Rw, dw)
        kwt = _mindlin(G_pw, Rw, dw) if muw > 0 else np.zeros(len(w))
        if p.sliding == "slip":
            kwt = np.where(w.sliding, 0.0, kwt)
        cwn = beta * np.sqrt(m[q] * kwn)
        cwt = p.tangential_damping * beta * np.sqrt(m[q] * kwn) * (kwt > 0)
        d_w = -(r[q] - dw / 2)[:, None] * wn_
        mw = len(w)
        Bw = np.zeros((mw, 3, 6))
        Bw[:, :, 0:3] = np.broadcast_to(np.eye(3), (mw, 3, 3))
        Bw[:, :, 3:6] = -_skew(d_w) / r[q][:, None, None]      # contact point u + θ × d
        idx_w = 6 * q[:, None] + np.arange(6)

        N = 6 * n

        def assemble(wn_p, wt_p, wn_w, wt_w):
            rows, cols, vals = [], [], []
            if mp:
                Ep = _element(Bp, nrm, wn_p, wt_p)
                rows.append(np.repeat(idx_p, 12, axis=1).ravel())
                cols.append(np.tile(idx_p, (1, 12)).ravel())
                vals.append(Ep.ravel())
            if mw:
                Ew_ = _element(Bw, wn_, wn_w, wt_w)
                rows.append(np.repeat(idx_w, 6, axis=1).ravel())
                cols.append(np.tile(idx_w, (1, 6)).ravel())
                vals.append(Ew_.ravel())
            if not rows:
                return sp.csr_matrix((N, N))
            return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                         np.concatenate(cols))), shape=(N, N))

        K0 = assemble(kn, kt, kwn, kwt)
        Bc = assemble(cn, ct, cwn, cwt)
        if p.geometric and mp:
            ell = np.linalg.norm(pos[j] - pos[i], axis=1)
            g = -c.normal_force / ell
            Bt = np.zeros((mp, 3, 12))
            Bt[:, :, 0:3] = -eye
            Bt[:, :, 6:9] = eye
            Eg = _element(Bt, nrm, np.zeros(mp), g)
            Kg = sp.csr_matrix((Eg.ravel(), (np.repeat(idx_p, 12, axis=1).ravel(),
                                             np.tile(idx_p, (1, 12)).ravel())), shape=(N, N))
        else:
            Kg = None

        # outputs: c_g = Σ_{contacts on walls of kind g} B'ᵀ K_w e
        kinds = sorted({pk.wall_kinds[name] for name in pk.wall_names}) if pk.wall_names else []
        kind_of_wall = np.array([kinds.index(pk.wall_kinds[name]) for name in pk.wall_names],
                                int)
        ne = wn_ @ e if mw else np.zeros(0)
        tvec = e[None, :] - ne[:, None] * wn_         # (I − n n) e

        def out_vec(wn_w, wt_w, g):
            sel = kind_of_wall[w.wall] == g if mw else np.zeros(0, bool)
            f = wn_w[sel, None] * ne[sel, None] * wn_[sel] + wt_w[sel, None] * tvec[sel]
            contrib = np.einsum("mak,ma->mk", Bw[sel], f)
            out = np.zeros(N)
            np.add.at(out, idx_w[sel].ravel(), contrib.ravel())
            return out

        # active dofs: grains with a contact; rotations only when coupled
        has_contact = np.zeros(n, bool)
        has_contact[i] = True
        has_contact[j] = True
        has_contact[q] = True
        self.rattlers = np.flatnonzero(~has_contact)
        absK = abs(K0) + abs(Bc)
        if Kg is not None:
            absK = absK + abs(Kg)
        rowsum = np.asarray(absK.sum(axis=1)).ravel()
        dof_grain = np.repeat(np.arange(n), 6)
        is_rot = np.tile(np.r_[np.zeros(3, bool), np.ones(3, bool)], n)
        scale = np.maximum(rowsum.reshape(n, 6).max(axis=1), 1e-300)
        coupled = rowsum > 1e-13 * scale[dof_grain]
        active = has_contact[dof_grain] & (~is_rot | coupled)
        self.active = np.flatnonzero(active)
        self.n_dof = len(self.active)
        A_sel = self.active

        def sel(Mx):
            return Mx.tocsr()[A_sel][:, A_sel].tocsc()

        # mass, drag (translations: m, 6πηr; rotations in scaled coordinates θ' = rθ: I/r²)
        mdiag = np.empty((n, 6))
        mdiag[:, :3] = m[:, None]
        mdiag[:, 3:] = (inertia / r**2)[:, None]
        drag = np.zeros((n, 6))
        if p.global_:
            drag += p.drag_rate * mdiag
        if p.air:
            drag[:, :3] += (6 * math.pi * p.air_viscosity * r)[:, None]
            drag[:, 3:] += (8 * math.pi * p.air_viscosity * r**3 / r**2)[:, None]
        mdiag = mdiag.ravel()
        drag = drag.ravel()
        self.M = sp.diags(mdiag[A_sel]).tocsc()
        self.K0 = sel(K0)
        self.Bc = sel(Bc)
        self.Bd = sp.diags(drag[A_sel]).tocsc()
        self.Kg = sel(Kg) if Kg is not None else None
        # K⁰ of a subset of the contacts, weighted (simulators.dem.humid's contact classes)
        self._weighted_stiffness = lambda pair_w, wall_w: sel(assemble(
            kn * pair_w, kt * pair_w, kwn * wall_w, kwt * wall_w))
        one = np.zeros((n, 6))
        one[:, :3] = e
        one = one.ravel()
        self.one = one[A_sel]
        self.b = mdiag[A_sel] * self.one
        self.static_mass = float(pk.total_mass)
        self.active_mass = float(self.b @ self.one)
        # rattlers in closed form: m b / (b − iωm), b their translational drag coefficient
        self.rattler_mass = m[self.rattlers]
        self.rattler_drag = drag.reshape(n, 6)[self.rattlers, 0]
        # outputs by group: K-part, C-part (−iω), relax part
        self.groups = kinds + ["drag"]
        outK, outC = [], []
        for g in range(len(kinds)):
            outK.append(out_vec(kwn, kwt, g)[A_sel])
            outC.append(out_vec(cwn, cwt, g)[A_sel])
        outK.append(np.zeros(self.n_dof))
        outC.append(drag[A_sel] * self.one)
        self.outK = np.array(outK)
        self.outC = np.array(outC)
        self.n_contacts = (mp, mw)

    def stiffness_by_class(self, pair_class, wall_class, n_classes):
        """K⁰ split by contact class: [K_c for c < `n_classes`] on the active DOFs, Σ K_c = K⁰.

        `pair_class` and `wall_class` give the class (0 … n_classes − 1) of every pair and
        wall contact of the packing, in its order.
        """
        pc, wc = np.asarray(pair_class), np.asarray(wall_class)
        if pc.shape != (self.n_contacts[0],) or wc.shape != (self.n_contacts[1],):
            raise ValueError(f"`pair_class` and `wall_class` must have {self.n_contacts} "
                             f"entries, got {pc.shape} and {wc.shape}.")
        return [self._weighted_stiffness((pc == c).astype(float), (wc == c).astype(float))
                for c in range(int(n_classes))]

    # ------------------------------------------------------------ scalar functions
    def _relax(self, omega):
        p = self.params
        if not p.relax:
            return np.zeros_like(omega)
        t = p.relaxation_time
        return (-1j * omega * t) / (1 - 1j * omega * t)

    def matrix(self, omega):
        """A(ω) = K⁰[1 + s·relax] + K_geo − iω(B_contact + B_drag) − ω² M (sparse, CSC)."""
        omega = complex(omega)
        A = self.K0 * (1 + self.params.relaxation_strength * self._relax(omega)) \
            - 1j * omega * (self.Bc + self.Bd) - omega**2 * self.M
        if self.Kg is not None:
            A = A + self.Kg
        return A.tocsc()

    def out_vectors(self, omega):
        """c_g(ω) for every group (rows), so that M̃_g = c_gᵀ A⁻¹ b."""
        s = self.params.relaxation_strength * self._relax(complex(omega))
        return self.outK * (1 + s) - 1j * complex(omega) * self.outC

    def _rattlers(self, omega):
        om = np.asarray(omega, complex)
        if not len(self.rattler_mass):
            return np.zeros(om.shape, complex)
        mr, br = self.rattler_mass, self.rattler_drag
        with np.errstate(divide="ignore", invalid="ignore"):
            val = (mr * br)[None, :] / (br[None, :] - 1j * om.ravel()[:, None] * mr[None, :])
        val = np.where(om.ravel()[:, None] == 0, mr[None, :], np.nan_to_num(val))
        return val.sum(axis=1).reshape(om.shape)

    def factor(self, omega, matrix=None):
        """Sparse LU of A(ω) (SuperLU) in a geometric nested-dissection order of the grains
        (of `matrix` instead, when given: another pencil on the same DOFs)."""
        perm = self._ordering()
        A = (self.matrix(omega) if matrix is None else matrix)[perm][:, perm].tocsc()
        with _single_thread_blas():
            lu = spla.splu(A, permc_spec="NATURAL", diag_pivot_thresh=0.01,
                           options={"SymmetricMode": True})
        return _PermutedLU(lu, perm)

    def _ordering(self):
        """DOF permutation: grains in nested-dissection order of the contact graph.

        METIS (pymetis) when installed, else recursive coordinate bisection with the grains
        that touch across each cut ordered last. SuperLU's own orderings fill 3-D contact
        networks badly; on the 5 000-grain cup (30 k DOF) METIS gives 11.8 M factor entries and
        1.9 s, bisection 22 M and 4.7 s, MMD on AᵀA + A 16 M and 4.3 s (one thread).
        """
        if getattr(self, "_perm", None) is not None:
            return self._perm
        pk = self.packing
        n = pk.n_particles
        pairs = pk.contacts.pairs
        G = sp.csr_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        G = (G + G.T).tocsr()
        G.sum_duplicates()
        grains = np.unique(self.active // 6)
        try:
            order = _metis_order(G, grains)
        except ImportError:
            order = _bisection_order(G, pk.positions, grains)
        rank = np.full(n, n, int)
        rank[order] = np.arange(len(order))
        self._perm = np.lexsort((self.active, rank[self.active // 6]))
        return self._perm

    # ------------------------------------------------------------ direct solves
    def direct(self, omega, *, return_check=False):
        """M̃ by sparse direct factorisation at each ω (the reference).

        Returns a dict group → complex array with "total" (momentum form, Eq. `netforce`
        second line), the groups (wall kinds and "drag", wall-force form, first line), and with
        `return_check` also "total_walls" = Σ groups, equal to "total" by Newton's third law.
        """
        om = np.atleast_1d(np.asarray(omega, complex))
        out = {g: np.zeros(om.shape, complex) for g in self.groups}
        tot = np.zeros(om.shape, complex)
        for k, w in np.ndenumerate(om):
            if w == 0:
                tot[k] = self.active_mass
                wz = 1e-9 * self.omega_scale()
            else:
                wz = w
            x = self.factor(wz).solve(self.b.astype(complex))
            if w != 0:
                tot[k] = self.active_mass + w**2 * (self.b @ x)
            cg = self.out_vectors(wz) @ x
            for gi, g in enumerate(self.groups):
                out[g][k] = cg[gi]
        rat = self._rattlers(om)
        out["drag"] = out["drag"] + rat
        out["total"] = tot + rat
        if return_check:
            out["total_walls"] = sum(out[g] for g in self.groups)
        return out

    def omega_scale(self):
        """√(k/m) of a typical contact: the scale of the grain-level frequencies (rad/s)."""
        d = self.K0.diagonal()
        mm = self.M.diagonal()
        ok = d > 0
        return float(np.sqrt(np.median(d[ok] / mm[ok]))) if ok.any() else 1.0

    # ------------------------------------------------------------ reduced model
    def rom(self, omega, *, tol=ROM_TOL, max_shifts=40, moments=24, split=False, verbose=False):
        """A rational Krylov reduced model valid over `omega` (cached; see `ReducedModel`)."""
        om = np.atleast_1d(np.asarray(omega, complex)).ravel()
        lo, hi = float(np.min(om.real)), float(np.max(om.real))
        for r in self._roms:
            if r.lo <= lo and r.hi >= hi and r.tol <= tol and r.covers(om):
                return r
        r = ReducedModel.build(self, om, tol=tol, max_shifts=max_shifts, moments=moments,
                               split=split, verbose=verbose)
        self._roms.append(r)
        return r


def _metis_order(G, grains):
    """METIS nested dissection of the contact graph restricted to `grains`."""
    import pymetis

    sub = G[grains][:, grains].tocsr()
    sub.setdiag(0)
    sub.eliminate_zeros()
    adj = pymetis.CSRAdjacency(sub.indptr.astype(np.int32), sub.indices.astype(np.int32))
    perm, _ = pymetis.nested_dissection(adj)
    return grains[np.asarray(perm, int)]


def _bisection_order(G, pos, grains):
    """Recursive bisection along the longest axis; grains touching across a cut go last."""
    n = G.shape[0]
    stack = [(grains, 0)]
    out = []
    while stack:                # iterative post-order: (subset, state)
        S, state = stack.pop()
        if state == 1 or len(S) <= 64:      # a separator (after both halves), or a leaf
            out.append(S)
            continue
        P = pos[S]
        ax = int(np.argmax(P.max(axis=0) - P.min(axis=0)))
        o = np.argsort(P[:, ax], kind="stable")
        h = len(S) // 2
        left, right = S[o[:h]], S[o[h:]]
        in_right = np.zeros(n, bool)
        in_right[right] = True
        sub = G[left]
        touches = np.zeros(len(left), bool)
        rows = np.repeat(np.arange(len(left)), np.diff(sub.indptr))
        touches[np.unique(rows[in_right[sub.indices]])] = True
        sep, left = left[touches], left[~touches]
        stack.append((sep, 1))
        stack.append((right, 0))
        stack.append((left, 0))
    return np.concatenate(out) if out else np.zeros(0, int)


class _PermutedLU:
    """An LU of P A Pᵀ that solves A x = b."""

    def __init__(self, lu, perm):
        self.lu = lu
        self.perm = perm
        self.nnz = lu.L.nnz + lu.U.nnz

    def solve(self, b):
        b = np.asarray(b)
        with _single_thread_blas():
            y = self.lu.solve(np.ascontiguousarray(b[self.perm], dtype=complex))
        x = np.empty_like(y)
        x[self.perm] = y
        return x


# ---------------------------------------------------------------- reduced-order model
def _orth_extend(V, X, drop=1e-10):
    """Extend the orthonormal columns V by the columns of X (two Gram–Schmidt passes)."""
    keep = []
    for x in X.T:
        x = np.array(x, float)
        nx = np.linalg.norm(x)
        if nx == 0:
            continue
        x /= nx
        for _ in range(2):
            if V.shape[1]:
                x -= V @ (V.T @ x)
            if keep:
                Q = np.array(keep).T
                x -= Q @ (Q.T @ x)
        nn = np.linalg.norm(x)
        if nn > drop:
            keep.append(x / nn)
    if not keep:
        return V
    return np.hstack([V, np.array(keep).T])


@dataclass
class ReducedModel:
    """Projection of the packing's equations on a real basis V (rational Krylov).

    A_r(ω) = Vᵀ A(ω) V keeps the structure (real symmetric K, B, M; symmetric positive M):
    M̃_r(−ω*) = M̃_r*(ω), ω M₂ ≥ 0 and no pole in the upper half plane hold exactly for the
    model. Evaluated in pole–residue form, Eq. `normal`, after linearising the pencil.

    Attributes
    ----------
    shifts : complex expansion points (each one sparse LU)
    estimate : estimated max relative error over the candidate set (change of the model when
        the last shift was added, a conservative estimate of the final model's error)
    residual : relative residuals ‖A V y − b‖/‖b‖ at sample frequencies (dict ω → value)
    """

    system: LinearResponse
    V: np.ndarray
    shifts: list
    lo: float
    hi: float
    tol: float
    estimate: float = np.inf
    history: list = field(default_factory=list)
    residual: dict = field(default_factory=dict)
    build_time: float = 0.0
    candidates: np.ndarray | None = None

    _ARRAYS = ("K0r", "Br", "Mr", "Kgr", "br", "oKr", "oCr")

    def __post_init__(self):
        if self.V is not None:
            self._project()

    def to_arrays(self):
        """The projected model as plain arrays (for a disk cache; the basis V is left out)."""
        out = {k: getattr(self, k) for k in self._ARRAYS if getattr(self, k) is not None}
        out["shifts"] = np.asarray(self.shifts, complex)
        out["meta"] = np.array([self.lo, self.hi, self.tol, self.estimate, self.build_time])
        if self.candidates is not None:
            out["candidates"] = self.candidates
        return out

    @classmethod
    def from_arrays(cls, system, arrays):
        """Rebuild a model written by `to_arrays` on the (re-assembled) `system`."""
        lo, hi, tol, est, bt = np.asarray(arrays["meta"], float)
        rom = cls(system, None, list(np.asarray(arrays["shifts"])), lo, hi, tol, est,
                  build_time=bt, candidates=arrays.get("candidates"))
        for k in cls._ARRAYS:
            setattr(rom, k, np.asarray(arrays[k]) if k in arrays else None)
        rom._modal = None
        return rom

    def _project(self, previous=None):
        """Vᵀ(K, B, M, K_geo)V; with the model on the first columns of V (`previous`), only
        the new blocks are computed (the matrices are symmetric): O(n r k), not O(n r²)."""
        s = self.system
        V = self.V
        r0 = previous.size if previous is not None else 0
        Vn = V[:, r0:]
        for name, A in (("K0r", s.K0), ("Br", s.Bc + s.Bd), ("Mr", s.M), ("Kgr", s.Kg)):
            if A is None:
                setattr(self, name, None)
                continue
            AVn = A @ Vn
            new = Vn.T @ AVn
            if r0:
                off = V[:, :r0].T @ AVn
                new = np.block([[getattr(previous, name), off], [off.T, new]])
            setattr(self, name, new)
        self.br = V.T @ s.b
        self.oKr = s.outK @ V
        self.oCr = s.outC @ V
        self._modal = None

    @property
    def size(self):
        return self.Mr.shape[0]

    def covers(self, om):
        """Whether `om` lies in the band and near the axis the candidates spanned."""
        om = np.asarray(om, complex)
        width = max(self.hi - self.lo, 1e-12 * max(abs(self.hi), 1.0))
        im = np.max(np.abs(self.candidates.imag)) if self.candidates is not None else 0.0
        return bool(np.all(np.abs(om.imag) <= im + 1e-6 * width))

    # evaluation ------------------------------------------------------------------
    def _solve_reduced(self, omega):
        s = self.system
        st = s.params.relaxation_strength
        ys = []
        for w in np.ravel(omega):
            A = self.K0r * (1 + st * s._relax(w)) - 1j * w * self.Br - w**2 * self.Mr
            if self.Kgr is not None:
                A = A + self.Kgr
            with _single_thread_blas():
                ys.append(np.linalg.solve(A, self.br.astype(complex)))
        return np.array(ys)  # (nω, r)

    def _linearise(self):
        """State-space form s z = 𝒜 z + F, s = −iω, states (y, s y[, relaxation w]), and its
        modes: (λ, eigenvectors X, F in the modes c, outputs of each mode c_n ℓ_g·x_n)."""
        if self._modal is not None:
            return self._modal
        p = self.system.params
        r = self.size
        Minv = np.linalg.inv(self.Mr)
        K = self.K0r + (self.Kgr if self.Kgr is not None else 0)
        Z = np.zeros((r, r))
        I = np.eye(r)
        if p.relax:
            st, tau = p.relaxation_strength, p.relaxation_time
            Amat = np.block([[Z, I, Z],
                             [-Minv @ K, -Minv @ self.Br, -Minv @ (st * self.K0r)],
                             [Z, I, -I / tau]])
            Fv = np.concatenate([np.zeros(r), Minv @ self.br, np.zeros(r)])
        else:
            Amat = np.block([[Z, I], [-Minv @ K, -Minv @ self.Br]])
            Fv = np.concatenate([np.zeros(r), Minv @ self.br])
        with _single_thread_blas():
            lam, X = np.linalg.eig(Amat)
            coef = np.linalg.solve(X, Fv)
        W = X[:r].T @ self.oKr.T + X[r:2 * r].T @ self.oCr.T       # (nstates, ngroups)
        if p.relax:
            W = W + p.relaxation_strength * (X[2 * r:].T @ self.oKr.T)
        self._modal = (lam, X, coef, coef[:, None] * W)
        return self._modal

    def poles(self):
        """Complex resonance frequencies ω_n = iλ_n of the reduced pencil (Eq. `normal`)."""
        return 1j * self._linearise()[0]

    def _outputs_from_states(self, omega, modal):
        p = self.system.params
        om = np.ravel(np.asarray(omega, complex))
        if modal:       # M̃_g = Σ_n ℓ_g·x_n c_n / (s − λ_n): the outputs of each mode first
            lam, _, _, out_modes = self._linearise()
            return (1.0 / (-1j * om[:, None] - lam[None, :])) @ out_modes
        y = self._solve_reduced(om)
        out = y @ self.oKr.T + (-1j * om[:, None] * y) @ self.oCr.T   # (nω, ngroups)
        if p.relax:
            out = out + p.relaxation_strength * ((self.system._relax(om)[:, None] * y) @ self.oKr.T)
        return out

    def evaluate(self, omega, *, modal=None):
        """M̃ by group ("total", wall kinds, "drag") at `omega` (array, complex allowed)."""
        s = self.system
        om = np.atleast_1d(np.asarray(omega, complex))
        if modal is None:   # pole–residue form once the modes exist (O(r) per ω after that)
            modal = om.size > 40 or self._modal is not None
        out = self._outputs_from_states(om, modal)
        res = {g: out[:, k].reshape(om.shape) for k, g in enumerate(s.groups)}
        res["drag"] = res["drag"] + s._rattlers(om)
        res["total"] = sum(res[g] for g in s.groups)
        zero = om == 0
        if np.any(zero):
            res["total"] = np.where(zero, s.static_mass, res["total"])
        return res

    def residual_at(self, omega):
        """Relative residual ‖A(ω) V y − b‖ / ‖b‖ of the reduced solution (full-size check)."""
        s = self.system
        if self.V is None:
            raise ValueError("this reduced model was loaded without its basis: no residual")
        y = self._solve_reduced([omega])[0]
        x = self.V @ y
        rvec = s.matrix(omega) @ x - s.b
        return float(np.linalg.norm(rvec) / np.linalg.norm(s.b))

    # construction ----------------------------------------------------------------
    @classmethod
    def build(cls, system, omega, *, tol=ROM_TOL, max_shifts=40, moments=24, lift=0.05,
              split=False, verbose=False):
        """Greedy rational Krylov: add Arnoldi vectors of A⁻¹b (and A⁻¹c_g) at the worst points.

        `omega` are the frequencies the model must serve (the candidate set; complex allowed).
        The first four shifts are log-spaced over the band; each later pass adds the candidate
        where the model changed most when the previous shifts were added and, while far from
        converged, the worst one well apart from it; the loop stops when that change is below
        `tol` relative to max |M̃| (the estimate reported) or after `max_shifts` shifts.
        Each shift costs one sparse LU and `moments` solves with it; shifts are lifted by
        `lift`·|Re ω| above the axis.
        """
        t0 = time.perf_counter()
        om = np.unique(np.asarray(omega, complex).ravel())
        om = om[om != 0]
        if om.size == 0:
            raise ValueError("`omega` must contain a non-zero frequency for a reduced model")
        lo, hi = float(om.real.min()), float(om.real.max())
        cand = om[np.linspace(0, om.size - 1, 4000).astype(int)] if om.size > 4000 else om
        s = system
        V = (s.one / np.linalg.norm(s.one))[:, None]
        order = np.argsort(np.abs(cand.real))
        nfirst = min(4, cand.size)
        planned = list(dict.fromkeys(
            cand[order[int(round((k + 0.5) * (len(order) - 1) / nfirst))]] for k in range(nfirst)))
        queue, later = planned[0::2], planned[1::2]    # two passes: the second gives a change

        def shift_for(c):
            # shifts sit a little above the axis (σ = ω(1 + i·lift)), where M̃ is smoother: each
            # shift's Krylov space then covers more of the band than one on the axis (measured
            # on the 1 000-grain cup, tol 1e-7: basis 544 vs 633 at lift 0.05 vs 0)
            return complex(c) + 1j * lift * abs(complex(c).real)

        shifts, sources, history = [], [], []
        prev = None
        est = np.inf
        rom = None
        mask_near = np.zeros(cand.size, bool)
        diff = np.ones(cand.size)
        n_in_model = 0
        while queue and len(shifts) < max_shifts:
            size_before = V.shape[1]
            while queue and len(shifts) < max_shifts:      # one pass: its batch of shifts
                c = queue.pop(0)
                sh = shift_for(c)
                if s.params.relax:      # raw Taylor moments: ill-conditioned beyond ~8
                    X = cls._moments(s, sh, min(moments, 8), split)
                else:
                    X = cls._arnoldi(s, sh, moments, split)
                V = _orth_extend(V, np.hstack([X.real, X.imag]))
                shifts.append(sh)
                sources.append(c)
                mask_near |= np.isclose(cand, c, rtol=1e-12, atol=0)
            if rom is not None and V.shape[1] == size_before:
                # nothing new at these shifts (their Krylov space is in V already): the model
                # did not change, which says nothing about convergence; skip their neighbours
                for c in sources[n_in_model:]:
                    mask_near |= np.abs(cand - c) <= 0.02 * abs(c)
                d = np.where(mask_near, -1, diff)
                if d.max() < 0:
                    break
                queue.append(cand[int(np.argmax(d))])
                n_in_model = len(shifts)
                continue
            last = rom
            rom = cls(s, None, list(shifts), lo, hi, tol)
            n_in_model = len(shifts)
            rom.V = V
            rom._project(previous=last)
            cur = rom._outputs_from_states(cand, modal=True)
            if prev is not None:
                scale = np.max(np.abs(cur.sum(axis=1))) + 1e-300
                if split:       # every group must converge
                    diff = np.abs(cur - prev).max(axis=1) / scale
                else:           # the total M̃ (the groups are one-sided without their vectors)
                    diff = np.abs(cur.sum(axis=1) - prev.sum(axis=1)) / scale
                est = float(diff.max())
                history.append((len(shifts), V.shape[1], est))
                if callable(verbose):   # a progress callback f(shifts, max_shifts, change)
                    verbose(len(shifts), max_shifts, est)
                elif verbose:
                    print(f"  shift {len(shifts)}: basis {V.shape[1]}, change {est:.2e}, "
                          f"{time.perf_counter() - t0:.0f} s", flush=True)
                if est < tol:
                    break
            if prev is None and later:
                queue, later, prev = later, [], cur
                continue
            # the worst point, and (while far from converged) the worst one well apart
            d = np.where(mask_near, -1, diff)
            k1 = int(np.argmax(d))
            queue.append(cand[k1])
            if est > 1e3 * tol:
                far = np.abs(np.log(np.abs(cand.real) / abs(cand[k1].real))) > 0.15
                d2 = np.where(far, d, -1)
                if d2.max() > 1e-2 * d[k1]:
                    queue.append(cand[int(np.argmax(d2))])
            prev = cur
        rom.shifts = list(shifts)       # every factorisation made (some may add nothing)
        rom.estimate = est
        rom.history = history
        rom.candidates = cand
        rom.build_time = time.perf_counter() - t0
        return rom

    @staticmethod
    def _arnoldi(s, sh, steps, split):
        """Shift-invert Arnoldi on the linearised pencil, one sparse LU at the shift.

        With s = −iω the equations read (K + sB + s²M) y = b, linearised for z = (y, s y) as
        s E z = 𝒜 z + (0, b). Each step applies (𝒜 − σE)⁻¹E, which costs one solve with
        A(σ) = K + σB + σ²M: w₁ = −A(σ)⁻¹[M z₂ + (B + σM) z₁], w₂ = z₁ + σ w₁. The Arnoldi
        vectors are orthonormal in the 2n-space (well conditioned for many steps, unlike raw
        Taylor moments). Only the displacement halves z₁ enter the real basis V: they span the
        second-order Krylov space, and the velocity halves add little for twice the size
        (measured on the 1 000-grain cup: the same error with 13 % fewer columns).
        """
        lu = s.factor(sh)
        sig = -1j * complex(sh)
        Bsum = s.Bc + s.Bd
        starts = [s.b.astype(complex)]
        if split:
            for v in s.out_vectors(sh):
                if np.any(v):
                    starts.append(v.astype(complex))
        cols = []
        for k, b0 in enumerate(starts):
            nsteps = steps if k == 0 else max(steps // 2, 1)
            w1 = -lu.solve(b0)
            Z = [np.concatenate([w1, sig * w1])]
            Z[0] /= np.linalg.norm(Z[0])
            for _ in range(nsteps):
                z1, z2 = Z[-1][:s.n_dof], Z[-1][s.n_dof:]
                w1 = -lu.solve(s.M @ z2 + Bsum @ z1 + sig * (s.M @ z1))
                w = np.concatenate([w1, z1 + sig * w1])
                Q = np.array(Z).T
                for _ in range(2):
                    w = w - Q @ (Q.conj().T @ w)
                nw = np.linalg.norm(w)
                if nw < 1e-13:
                    break
                Z.append(w / nw)
            cols.extend(z[:s.n_dof] for z in Z)
        return np.array(cols).T

    @staticmethod
    def _moments(s, sh, moments, split):
        """Taylor moments x_j of A(σ+h)⁻¹ r at the shift σ, for r = b and r = c_g(σ)."""
        lu = s.factor(sh)
        p = s.params
        # Taylor coefficients of φ_k at σ: const, −iω, −ω², relax
        h = max(abs(sh), 1.0) * 0.1
        coefs = {
            "K": np.r_[1.0, np.zeros(moments)],
            "B": np.r_[-1j * sh, -1j, np.zeros(moments - 1)] if moments >= 1 else np.r_[-1j * sh],
            "M": np.r_[-sh**2, -2 * sh, -1.0, np.zeros(max(moments - 2, 0))][:moments + 1],
        }
        if p.relax:
            tau = p.relaxation_time
            g = 1 / (1 - 1j * sh * tau)
            rel = np.array([1 - g] + [-(1j * tau) ** k * g ** (k + 1) for k in range(1, moments + 1)])
            coefs["K"] = coefs["K"] + p.relaxation_strength * rel
        Bsum = s.Bc + s.Bd

        def apply_k(k, x):
            y = coefs["B"][k] * (Bsum @ x) + coefs["M"][k] * (s.M @ x)
            if coefs["K"][k] != 0:
                y = y + coefs["K"][k] * (s.K0 @ x)
            return y

        rhs = [(s.b.astype(complex), moments)]
        if split:
            cg = s.out_vectors(sh)
            for v in cg:
                if np.any(v):
                    rhs.append((v.astype(complex), max(moments // 2, 1)))
        cols = []
        for r0, nmom in rhs:
            xs = [lu.solve(r0)]
            for j in range(1, nmom + 1):
                acc = np.zeros_like(xs[0])
                for k in range(1, j + 1):
                    acc += h**k * apply_k(k, xs[j - k])
                xs.append(-lu.solve(acc))
            cols.extend(xs)
        return np.array(cols).T


# ---------------------------------------------------------------- caching and entry points
_CACHE: OrderedDict = OrderedDict()
_CACHE_SIZE = 6


def _packing_key(packing):
    h = hashlib.sha256(packing.key().encode())
    c, w = packing.contacts, packing.wall_contacts
    for a in (packing.radii, packing.masses, packing.inertia, c.pairs, c.overlaps, c.sliding,
              w.particle, w.wall, w.overlaps, w.sliding):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr(sorted(packing.material.items())).encode())
    h.update(repr(sorted((packing.wall_material or {}).items())).encode())
    return h.hexdigest()[:20]


def linear_response(packing, **params) -> LinearResponse:
    """The linearised system of `packing` (cached by packing key and parameters)."""
    prm = ResponseParams(**params)
    key = (_packing_key(packing), tuple(sorted(asdict(prm).items())))
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    sysm = LinearResponse(packing, prm)
    _CACHE[key] = sysm
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return sysm


def effective_mass(packing, omega, *, damping="local", split=False, method="auto",
                   rom_tol=ROM_TOL, **params):
    """Dynamic effective mass M̃(ω) of a packing shaken by its walls (Eq. `netforce`).

    Parameters
    ----------
    packing : Packing
        A static packing with its contacts.
    omega : float, complex or array
        Angular frequencies (rad/s); complex values give the analytic continuation.
    damping : {"local", "global", "both", "none"}
        Contact damping, global drag, both, or none (air drag only); see `ResponseParams`.
    split : bool
        Return a dict with "bottom", "side" (and any other wall kind), "drag" and "total".
    method : {"auto", "direct", "rom"}
        Per-frequency sparse LU (reference), the reduced model, or direct for ≤ 8 points.
    rom_tol : float
        Tolerance of the reduced model (relative change on the candidate frequencies).
    **params
        Further `ResponseParams` fields (restitution, beta, drag_rate, air, sliding, ...).

    Returns
    -------
    complex ndarray shaped like `omega` (kg), or a dict of them with ``split=True``.
    """
    if method not in ("auto", "direct", "rom"):
        raise ValueError(f"`method` must be 'auto', 'direct' or 'rom', got {method!r}")
    om = np.asarray(omega, complex)
    if not np.all(np.isfinite(om)):
        raise ValueError("`omega` must be finite")
    sysm = linear_response(packing, damping=damping, **params)
    if method == "auto":
        method = "direct" if om.size <= 8 else "rom"
    if method == "rom" and np.all(om == 0):
        method = "direct"
    if method == "direct":
        res = sysm.direct(om)
    else:
        rom = sysm.rom(om, tol=rom_tol)
        res = rom.evaluate(om)
    res = {k: np.asarray(v).reshape(om.shape) for k, v in res.items()}
    if not split:
        return res["total"]
    for kind in ("bottom", "side"):
        res.setdefault(kind, np.zeros(om.shape, complex))
    return res
