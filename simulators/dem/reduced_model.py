"""Reduced-order model of a linearised packing: rational Krylov projection on a real basis.

Moment matching at complex shifts (shift-invert Arnoldi on the linearised pencil, one sparse LU
per shift) placed by bisection of the band in ln f until an error estimate (the model against
its nested model without the last Arnoldi steps of every shift) meets the tolerance at every
requested frequency (`ReducedModel.build`), a real orthonormal basis V that contains the
rigid translation: the reduced pencil Vᵀ A(ω) V keeps the symmetry M̃(−ω*) = M̃*(ω), passivity
and stability of the full one, and is evaluated in pole–residue form (paper Eq. `normal`).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from simulators.dem.blas_threads import single_thread_blas

if TYPE_CHECKING:   # the system imports this module to build its models
    from simulators.dem.linear_system import LinearResponse

__all__ = ["ReducedModel", "orth_extend", "ROM_TOL", "EXTRA"]

ROM_TOL = 1e-9
"""Default tolerance of the reduced model: its error estimate, |M̃_r(ω) − M̃(ω)| / |M̃(ω)|, at
every candidate."""

EST_FLOOR = 1e-12
"""Smallest error estimate reported: the round-off of the projected and the direct solves
(measured 1e-15–1e-13 relative on the committed 300- and 500-grain packings)."""

MIN_GAP = 0.01
"""Narrowest gap between shifts (in ln f) that the refinement splits."""

N_CHECK = 3
"""Direct check solves of the final model inside the build (`ReducedModel.build`)."""

EXTRA = 8
"""Arnoldi steps per shift beyond `moments`: the nested model without them gives the estimate."""

NEIGHBOUR = 0.02
"""Half-width (in ln f) over which the estimate takes the largest difference of the models."""


def _dropped(steps, moments, extra):
    """Steps of a block of `steps` (run for `moments` + `extra`) left out of the nested model."""
    return max(1, round(steps * extra / (moments + extra)))


def _neighbour_max(lnf, d, half):
    """max of `d` over |ln f − ln f_k| ≤ `half` at every k."""
    order = np.argsort(lnf)
    x, y = lnf[order], d[order]
    lo = np.searchsorted(x, x - half, side="left")
    hi = np.searchsorted(x, x + half, side="right")
    out = np.empty_like(d)
    out[order] = [y[a:b].max() for a, b in zip(lo, hi, strict=True)]
    return out


def _scale(out):
    """|M̃(ω)| of outputs by group (rows: ω), floored at 1e-3 of its maximum: the error scale."""
    tot = np.abs(out.sum(axis=1))
    return np.maximum(tot, 1e-3 * tot.max() + 1e-300)


def orth_extend(V, X, drop=1e-10, block=True):
    """Extend the orthonormal columns V by the columns of X: block Gram–Schmidt against V
    (BLAS-3), two passes, then within the new columns; a column whose relative remainder is
    below `drop` is left out. The kept columns, renormalised from remainders as small as
    `drop`, get one more block pass against V and within themselves.

    ``block=False``: column by column (two passes against V and the kept columns each), the
    order of operations the glove-box basis (`simulators.dem.humid`) was checked with; it
    keeps a few near-dependent columns the block form leaves out, and its campaign's numbers."""
    if not block:
        return _extend_by_columns(V, X, drop)
    X = np.array(X, float, ndmin=2)
    nx = np.linalg.norm(X, axis=0)
    X = X[:, nx > 0] / nx[nx > 0]
    if not X.shape[1]:
        return V
    for _ in range(2):
        if V.shape[1]:
            X -= V @ (V.T @ X)
    Q = _orth_within(X, drop)
    if Q is None:
        return V
    if V.shape[1]:
        Q -= V @ (V.T @ Q)
    Q = _orth_within(Q, 0.5)
    return V if Q is None else np.hstack([V, Q])


def _extend_by_columns(V, X, drop):
    keep = []
    for x in np.array(X, float, ndmin=2).T:
        nx = np.linalg.norm(x)
        if nx == 0:
            continue
        x = x / nx
        for _ in range(2):
            if V.shape[1]:
                x -= V @ (V.T @ x)
            if keep:
                Q = np.array(keep).T
                x -= Q @ (Q.T @ x)
        nn = np.linalg.norm(x)
        if nn > drop:
            keep.append(x / nn)
    return np.hstack([V, np.array(keep).T]) if keep else V


def _orth_within(X, drop):
    """Orthonormal columns from those of X (Gram–Schmidt, two passes), dropping a column
    whose remainder has a norm below `drop`."""
    Q = np.empty_like(X)
    m = 0
    for x in X.T:
        for _ in range(2):
            if m:
                x = x - Q[:, :m] @ (x @ Q[:, :m])
        nn = np.linalg.norm(x)
        if nn > drop:
            Q[:, m] = x / nn
            m += 1
    return Q[:, :m] if m else None


@dataclass
class ReducedModel:
    """Projection of the packing's equations on a real basis V (rational Krylov).

    A_r(ω) = Vᵀ A(ω) V keeps the structure (real symmetric K, B, M; symmetric positive M):
    M̃_r(−ω*) = M̃_r*(ω), ω M₂ ≥ 0 and no pole in the upper half plane hold exactly for the
    model. Evaluated in pole–residue form, Eq. `normal`, after linearising the pencil.

    Attributes
    ----------
    shifts : complex expansion points (each one sparse LU)
    estimate : bound on the relative error max_ω |M̃_r − M̃| / |M̃| over the candidates (`build`)
    estimates : that bound at each candidate (array, the order of `candidates`)
    checks : the build's direct check solves, [(ω, estimate, true relative error)]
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
    estimates: np.ndarray | None = None
    checks: list = field(default_factory=list)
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
        for k in ("candidates", "estimates"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        if self.checks:
            out["checks"] = np.array(self.checks, complex)
        return out

    @classmethod
    def from_arrays(cls, system, arrays):
        """Rebuild a model written by `to_arrays` on the (re-assembled) `system`."""
        lo, hi, tol, est, bt = np.asarray(arrays["meta"], float)
        rom = cls(system, None, list(np.asarray(arrays["shifts"])), lo, hi, tol, est,
                  build_time=bt, candidates=arrays.get("candidates"),
                  estimates=arrays.get("estimates"))
        if "checks" in arrays:
            rom.checks = [(complex(w), float(e.real), float(t.real)) for w, e, t in arrays["checks"]]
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
        arrays = [self.V, self.candidates, self.estimates] + [getattr(self, k, None) for k in self._ARRAYS]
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
    def build(cls, system, omega, *, tol=ROM_TOL, max_shifts=60, moments=24, extra=EXTRA,
              lift=0.05, split=False, verbose=False, n_check=N_CHECK):
        """Rational Krylov by bisection of the band, until an error estimate meets `tol`.

        `omega` are the frequencies the model must serve (the candidate set; complex allowed);
        the error is |M̃_r(ω) − M̃(ω)| / |M̃(ω)| at each of them (|M̃| floored at 1e-3 max |M̃|),
        of the total M̃ or, with `split`, of every wall group.

        1. Four shifts log-spaced over the band; each shift runs `moments` + `extra`
           Arnoldi steps with its one sparse LU.
        2. The estimate of the model (all steps) is its difference from the nested model
           that drops the last `extra` steps of every shift, maximised over ±`NEIGHBOUR`
           in ln f (the difference has zeros the error has not). It bounds the error
           where the `extra` steps at least halve it (Krylov convergence at the nearest
           shift: measured 8–100× per 8 steps at the worst point on the 500-grain cup).
        3. Every gap between neighbouring shifts (in ln f, band edges included) whose
           estimate exceeds `tol` gets a shift in its middle (gaps narrower than `MIN_GAP`:
           a shift at their worst point instead); repeated until est ≤ `tol`.
        4. A round-off floor: 10 × the difference between the pole–residue and the direct
           evaluation of the reduced model at sample candidates (at least `EST_FLOOR`).
        5. `n_check` direct sparse solves, at the largest estimates of distinct gaps; one whose
           true error exceeds its estimate sends its gap back to step 3 (``checks`` keeps
           them: (ω, estimate, true error)).

        Unlike an estimate from the change at the last refinement (the error of the model
        before it), this one is the model's own: the tolerance is met with one refinement
        fewer. Stops early only at `max_shifts` or at the round-off floor, ``estimate`` >
        `tol` then says so. Each shift costs one sparse LU and `moments` + `extra` solves;
        shifts are lifted by `lift`·|Re ω| above the axis.
        """
        if extra < 1:
            raise ValueError(f"`extra` must be ≥ 1 (the nested model of the estimate), got {extra}")
        t0 = time.perf_counter()
        om = np.unique(np.asarray(omega, complex).ravel())
        om = om[om != 0]
        if om.size == 0:
            raise ValueError("`omega` must contain a non-zero frequency for a reduced model")
        lo, hi = float(om.real.min()), float(om.real.max())
        cand = om[np.linspace(0, om.size - 1, 4000).astype(int)] if om.size > 4000 else om
        s = system
        lnf = np.log(np.abs(cand))
        goal = max(tol, EST_FLOOR)
        shifts, sources, history, checks = [], [], [], []
        one = (s.one / np.linalg.norm(s.one))[:, None]
        # the model (all steps) and the nested one (without the last `extra` of each shift)
        state = {"full": None, "small": None, "V": one, "Vs": one}

        def shift_for(c):
            # shifts sit a little above the axis (σ = ω(1 + i·lift)), where M̃ is smoother: each
            # shift's Krylov space then covers more of the band than one on the axis (measured
            # on the 1 000-grain cup, tol 1e-7: basis 544 vs 633 at lift 0.05 vs 0)
            return complex(c) + 1j * lift * abs(complex(c).real)

        def model(key, V):
            last = state[key]
            if last is not None and V.shape[1] == last.size:
                return last
            rom = cls(s, None, list(shifts), lo, hi, tol)
            rom.V = V
            rom._project(previous=last)
            state[key] = rom
            return rom

        def add(points):
            """Arnoldi vectors at `points` into both bases; the estimate of the new model."""
            for c in points:
                sh = shift_for(c)
                if s.params.relax:      # raw Taylor moments: ill-conditioned beyond ~8
                    blocks = cls._moments(s, sh, min(moments + extra, 8), split, blocks=True)
                else:
                    blocks = cls._arnoldi(s, sh, moments + extra, split, blocks=True)
                full = np.hstack(blocks)
                small = np.hstack([b[:, :b.shape[1] - _dropped(b.shape[1] - 1, moments, extra)]
                                   for b in blocks])
                state["V"] = orth_extend(state["V"], np.hstack([full.real, full.imag]))
                state["Vs"] = orth_extend(state["Vs"], np.hstack([small.real, small.imag]))
                shifts.append(sh)
                sources.append(c)
            cur = model("full", state["V"])._outputs_from_states(cand, modal=True)
            nested = model("small", state["Vs"])._outputs_from_states(cand, modal=True)
            if split:       # every group must converge
                d = np.abs(cur - nested).max(axis=1) / _scale(cur)
            else:
                d = np.abs(cur.sum(axis=1) - nested.sum(axis=1)) / _scale(cur)
            return np.maximum(_neighbour_max(lnf, d, NEIGHBOUR), EST_FLOOR)

        def gaps():
            """(lo, hi) in ln f of the intervals between neighbouring shifts and band edges."""
            e = np.log(np.r_[np.abs(cand).min(), sorted(abs(c) for c in sources),
                             np.abs(cand).max()])
            return list(zip(e[:-1], e[1:], strict=True))

        order = np.argsort(np.abs(cand.real))
        nfirst = min(4, cand.size)
        est = add(list(dict.fromkeys(
            cand[order[int(round((k + 0.5) * (len(order) - 1) / nfirst))]] for k in range(nfirst))))

        def report():
            history.append((len(shifts), state["V"].shape[1], float(est.max())))
            if callable(verbose):   # a progress callback f(shifts, max_shifts, estimate)
                verbose(len(shifts), max_shifts, float(est.max()))
            elif verbose:
                print(f"  shift {len(shifts)}: basis {state['V'].shape[1]}, estimate "
                      f"{est.max():.2e}, {time.perf_counter() - t0:.0f} s", flush=True)

        report()
        while True:
            if est.max() <= goal:
                est = np.maximum(est, cls._roundoff(state["full"], cand))
                if est.max() > goal:
                    break               # the round-off floor: more shifts cannot help
                checks = cls._checks(state["full"], cand, est, sources, n_check)
                failed = [w for w, e, err in checks if err > e]
                if not failed:
                    break
                for w in failed:            # its gap is refined again
                    lw = np.log(abs(w))
                    for a, b in gaps():
                        if a <= lw <= b:
                            est[(lnf >= a) & (lnf <= b)] = np.inf
            if len(shifts) >= max_shifts:
                break
            todo = []               # (its largest estimate, middle) of each gap
            for a, b in gaps():
                inside = (lnf >= a) & (lnf <= b)
                if b - a < MIN_GAP or not inside.any() or est[inside].max() <= goal:
                    continue
                k = np.flatnonzero(inside)[np.argmin(np.abs(lnf[inside] - (a + b) / 2))]
                todo.append((est[inside].max(), cand[k]))
            if not todo:            # only narrow gaps left: a shift at the worst point itself
                k = int(np.argmax(est))
                if np.any(np.abs(np.asarray(sources) - cand[k]) <= 1e-12 * abs(cand[k])):
                    break           # a shift already: nothing more to add
                todo = [(est[k], cand[k])]
            todo = sorted(todo, key=lambda g: -g[0])[:max_shifts - len(shifts)]
            est = add([g[1] for g in todo])
            report()
        if est.max() > goal:
            why = "max_shifts" if len(shifts) >= max_shifts else "the round-off floor"
            warnings.warn(f"reduced model: error estimate {est.max():.1e} above tol {tol:.1e} "
                          f"after {len(shifts)} shifts ({why})", RuntimeWarning, stacklevel=3)
        rom = state["full"]
        rom.shifts = list(shifts)       # every factorisation made (some may add nothing)
        rom.estimates = est
        rom.estimate = float(est.max())
        rom.checks = checks
        rom.history = history
        rom.candidates = cand
        rom.build_time = time.perf_counter() - t0
        return rom

    @staticmethod
    def _roundoff(rom, cand, n=24):
        """Round-off floor of the model: 10 × max |pole–residue − direct reduced solve| /
        |M̃| at `n` candidates spread over the set (at least `EST_FLOOR`)."""
        k = np.unique(np.linspace(0, cand.size - 1, min(n, cand.size)).round().astype(int))
        modal = rom._outputs_from_states(cand[k], modal=True)
        solve = rom._outputs_from_states(cand[k], modal=False)
        diff = np.abs(modal - solve).max(axis=1) / _scale(solve)
        return max(EST_FLOOR, 10 * float(diff.max()))

    @staticmethod
    def _checks(rom, cand, est, sources, n):
        """Direct solves at `n` candidates: the largest estimate of each gap between shifts,
        the largest first. Returns [(ω, estimate, true relative error of the total M̃)]."""
        if n <= 0:
            return []
        lnf = np.log(np.abs(cand))
        gap = np.searchsorted(np.sort(np.log(np.abs(np.asarray(sources)))), lnf)
        best = {}
        for k in np.argsort(est)[::-1]:
            best.setdefault(int(gap[k]), int(k))
        picks = sorted(best.values(), key=lambda k: -est[k])[:n]
        w = cand[picks]
        ref = rom.system.direct(w)["total"]
        err = np.abs(rom.evaluate(w)["total"] - ref) / np.abs(ref)
        return [(complex(w[i]), float(est[k]), float(err[i])) for i, k in enumerate(picks)]

    @staticmethod
    def _arnoldi(s, sh, steps, split, blocks=False):
        """Shift-invert Arnoldi on the linearised pencil, one sparse LU at the shift.

        With s = −iω the equations read (K + sB + s²M) y = b, linearised for z = (y, s y) as
        s E z = 𝒜 z + (0, b). Each step applies (𝒜 − σE)⁻¹E, which costs one solve with
        A(σ) = K + σB + σ²M: w₁ = −A(σ)⁻¹[M z₂ + (B + σM) z₁], w₂ = z₁ + σ w₁. The Arnoldi
        vectors are orthonormal in the 2n-space (well conditioned for many steps, unlike raw
        Taylor moments). Only the displacement halves z₁ enter the real basis V: they span the
        second-order Krylov space, and the velocity halves add little for twice the size
        (measured on the 1 000-grain cup: the same error with 13 % fewer columns).
        With `blocks`, a list of one array per start vector (b, then the outputs with `split`).
        """
        lu = s.factor(sh)
        sig = -1j * complex(sh)
        Bsum = s.Bc + s.Bd
        starts = [s.b.astype(complex)]
        if split:
            for v in s.out_vectors(sh):
                if np.any(v):
                    starts.append(v.astype(complex))
        n = s.n_dof
        cols = []
        for k, b0 in enumerate(starts):
            nsteps = steps if k == 0 else max(steps // 2, 1)
            Z = np.empty((2 * n, nsteps + 1), complex)   # the Arnoldi vectors, columns
            w1 = -lu.solve(b0)
            Z[:, 0] = np.concatenate([w1, sig * w1])
            Z[:, 0] /= np.linalg.norm(Z[:, 0])
            m = 1
            for _ in range(nsteps):
                z1, z2 = Z[:n, m - 1], Z[n:, m - 1]
                w1 = -lu.solve(s.M @ z2 + Bsum @ z1 + sig * (s.M @ z1))
                w = np.concatenate([w1, z1 + sig * w1])
                Q = Z[:, :m]
                for _ in range(2):      # Qᴴw as (wᴴQ)*: no conjugate copy of Q
                    w = w - Q @ (w.conj() @ Q).conj()
                nw = np.linalg.norm(w)
                if nw < 1e-13:
                    break
                Z[:, m] = w / nw
                m += 1
            cols.append(Z[:n, :m].copy())
        return cols if blocks else np.hstack(cols)

    @staticmethod
    def _moments(s, sh, moments, split, blocks=False):
        """Taylor moments x_j of A(σ+h)⁻¹ r at the shift σ, for r = b and r = c_g(σ) (with
        `blocks`, a list of one array per r)."""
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
            cols.append(np.array(xs).T)
        return cols if blocks else np.hstack(cols)
