"""Linear response of a static packing: the dynamic effective mass M̃(ω) of the DEM cup.

The public entry points (`effective_mass`, `linear_response`, `LinearResponse`, `ReducedModel`,
`ResponseParams`, `AIR_VISCOSITY`); the work is done in

- `simulators.dem.response_params`: `ResponseParams`, Hertz/Mindlin tangent stiffnesses;
- `simulators.dem.linear_system`: `LinearResponse`, assembly of K, B, M, outputs, direct solves;
- `simulators.dem.sparse_lu`: nested-dissection ordering and SuperLU of A(ω);
- `simulators.dem.reduced_model`: `ReducedModel`, the rational Krylov model and its error estimate;
- `simulators.dem.response_cache`: `linear_response`, the memory-bounded cache of systems;
- `simulators.dem.blas_threads`: one BLAS thread around SuperLU (threadpoolctl).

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
matching at complex shifts placed by bisection of the band until an error estimate — the model
against its nested model without the last Arnoldi steps of each shift, checked by three direct
solves — meets the tolerance, a real orthonormal basis that contains the rigid translation 1): the reduced pencil
keeps the symmetry M̃(−ω*) = M̃*(ω), passivity and stability of the full one, and is evaluated
in pole–residue form (Eq. `normal`).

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

import numpy as np

from simulators.dem.linear_system import LinearResponse
from simulators.dem.reduced_model import ROM_TOL, ReducedModel
from simulators.dem.response_cache import linear_response
from simulators.dem.response_params import AIR_VISCOSITY, ResponseParams

__all__ = ["ResponseParams", "LinearResponse", "ReducedModel", "effective_mass",
           "linear_response", "AIR_VISCOSITY", "ROM_TOL"]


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
        Tolerance of the reduced model: its error estimate, |ΔM̃(ω)| / |M̃(ω)| at every
        frequency of `omega`, is at most this (`ReducedModel.build`; measured ≥ 4.9× the
        true error at every checked frequency on the tested packings).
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
