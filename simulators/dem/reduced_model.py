"""Reduced-order model of a linearised packing: rational Krylov projection on a real basis.

Moment matching at a few complex shifts chosen greedily across the band (shift-invert Arnoldi
on the linearised pencil, one sparse LU per shift), a real orthonormal basis V that contains the
rigid translation: the reduced pencil Vᵀ A(ω) V keeps the symmetry M̃(−ω*) = M̃*(ω), passivity
and stability of the full one, and is evaluated in pole–residue form (paper Eq. `normal`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from simulators.dem.blas_threads import single_thread_blas

if TYPE_CHECKING:   # the system imports this module to build its models
    from simulators.dem.linear_system import LinearResponse

__all__ = ["ReducedModel", "orth_extend", "ROM_TOL"]

ROM_TOL = 1e-9
"""Default stopping tolerance of the greedy rational Krylov model (relative change)."""


def orth_extend(V, X, drop=1e-10):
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

    def nbytes(self):
        """Memory held (bytes): the basis V, the projected matrices and the modal form."""
        arrays = [self.V, self.candidates] + [getattr(self, k, None) for k in self._ARRAYS]
        arrays += list(getattr(self, "_modal", None) or ())
        return sum(int(a.nbytes) for a in arrays if a is not None)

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
            with single_thread_blas():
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
        with single_thread_blas():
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
                V = orth_extend(V, np.hstack([X.real, X.imag]))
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
