"""The linearised packing: sparse K, B, M of paper Eqs. `EoM2`, `EoM3`, outputs, direct solves.

Every grain has three translations and three (scaled, θ' = rθ) rotations; every contact a 3 × 3
stiffness K = k_n n n + k_t (I − n n) (Eq. `sphpart`) on the relative displacement of its two
contact points; wall contacts tie a grain to the cup's displacement W. `LinearResponse` assembles
A(ω) = K(ω) − iω B − ω² M on the DOFs that something couples, the momentum input b = M 1 and the
wall outputs c_g, and solves A(ω) x = b directly (`direct`, the reference) or through a
`ReducedModel` (`rom`). The physics of the whole is in `simulators.dem.response`.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from analysis.contacts import effective_shear, effective_young
from simulators.dem.reduced_model import EXTRA, ROM_TOL, ReducedModel
from simulators.dem.response_params import (
    ResponseParams,
    contact_radius,
    hertz_tangent,
    mindlin_tangent,
    restitution_beta,
)
from simulators.dem.sparse_lu import dof_ordering, factor

__all__ = ["LinearResponse"]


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
        self.on_grow = None     # called with self when a reduced model is added (the cache)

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
            beta = p.beta if p.beta is not None else restitution_beta(p.restitution)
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
        Rs = contact_radius(r[i], r[j])
        kn = hertz_tangent(E_pp, Rs, dl)
        kt = mindlin_tangent(G_pp, Rs, dl) if mu > 0 else np.zeros(len(c))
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
        Rw = contact_radius(r[q])
        kwn = hertz_tangent(E_pw, Rw, dw)
        kwt = mindlin_tangent(G_pw, Rw, dw) if muw > 0 else np.zeros(len(w))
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
        """Sparse LU of A(ω) (SuperLU) in a nested-dissection order of the grains (of `matrix`
        instead, when given: another pencil on the same DOFs); see `simulators.dem.sparse_lu`."""
        return factor(self.matrix(omega) if matrix is None else matrix, self._ordering())

    def _ordering(self):
        """DOF permutation of the factorisations (`sparse_lu.dof_ordering`, computed once)."""
        if getattr(self, "_perm", None) is None:
            self._perm = dof_ordering(self.packing, self.active)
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
    def rom(self, omega, *, tol=ROM_TOL, max_shifts=60, moments=24, extra=EXTRA, split=False,
            verbose=False):
        """A rational Krylov reduced model valid over `omega` (kept with the system; see
        `ReducedModel`). Its memory counts in `nbytes` and thus in the cache's bound."""
        om = np.atleast_1d(np.asarray(omega, complex)).ravel()
        lo, hi = float(np.min(om.real)), float(np.max(om.real))
        for r in self._roms:
            if r.lo <= lo and r.hi >= hi and r.tol <= tol and r.covers(om):
                return r
        r = ReducedModel.build(self, om, tol=tol, max_shifts=max_shifts, moments=moments,
                               extra=extra, split=split, verbose=verbose)
        self._roms.append(r)
        if self.on_grow is not None:
            self.on_grow(self)
        return r

    def drop_roms(self, keep=1):
        """Forget all but the `keep` most recent reduced models (the cache's last resort)."""
        del self._roms[:max(len(self._roms) - keep, 0)]

    def nbytes(self):
        """Memory held (bytes): the sparse matrices, output vectors and reduced models."""
        total = sum(_nbytes(getattr(self, k, None)) for k in
                    ("M", "K0", "Bc", "Bd", "Kg", "one", "b", "outK", "outC", "active", "_perm"))
        return total + sum(r.nbytes() for r in self._roms)


def _nbytes(x):
    """Bytes of a numpy array or scipy sparse matrix (0 for None)."""
    if x is None:
        return 0
    if sp.issparse(x):
        return sum(getattr(x, k).nbytes for k in ("data", "indices", "indptr") if hasattr(x, k))
    return int(np.asarray(x).nbytes)
