"""Numba kernels of the DEM engine: neighbour lists, history remap and the step loops.

Private: `simulators.dem.engine.Simulation` validates inputs and calls these. Layout:

- particles: ``x, v, w`` (n, 3) positions, velocities (half step, v(n − ½)) and angular
  velocities; ``f, t`` (n, 3) each step's force and torque on every grain (set by the step's
  first sweep, `_own_forces`); ``r, m, inv_m, inv_i`` (n,); ``x0`` (n, 3) positions at the
  last neighbour-list build.
- half neighbour list as CSR: ``off`` (n + 1,), ``nbr`` (cap,), rows i hold j > i within
  r_i + r_j + skin; ``hist`` (cap, 3) is the Mindlin history displacement ξ of each slot,
  remapped to the new slots at every rebuild.
- walls (nw,): ``wtype`` 0 plane (``wpt`` point, ``wnrm`` inward normal), 1 cylinder inner
  side about z (``wpt[:2]`` centre, ``wrad`` radius); ``wbody`` the rigid body each wall moves
  with; ``whist`` (n, nw, 3) the grain–wall Mindlin history.
- bodies (nb,): ``boff`` (nb, 3) offset, ``bvel`` (nb, 3) velocity; ``bkind`` 0 fixed,
  1 prescribed (``series`` (nsteps + 1, nb, 6): offset and velocity at each step), 2 free along
  z with ``bmass`` and external force ``bfext`` (gravity included by the caller) and viscous
  ``bdamp``. Body 0 is the container: global damping drags grains relative to its velocity.
- ``P`` float parameters (indices in `simulators.dem.config`).

Contact law, one definition for both step loops (`_pair_contact`, `_own_forces`; cited to
`simulators.dem.contact_law`, tested there to 1e-10):
Hertz F = (4/3)E*√(R*δ)δ, k_n = 2E*√(R*δ), η_n = β√(m* k_n); Mindlin k_t = 8G*√(R*δ),
η_t = γ_t η_n; ξ rotated into the tangent plane (magnitude kept), ξ += v_t dt,
F_t = −k_t ξ − η_t v_t, capped at μ|F_n| with ξ = −(F_t + η_t v_t)/k_t (LAMMPS ``mindlin``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from simulators.dem import config as C

# FIRE (run_steps): steps of positive power before the step grows, growth, cut, mixing
FIRE_NMIN, FIRE_INC, FIRE_DEC, FIRE_ALPHA, FIRE_FALPHA, FIRE_DTMIN = 5, 1.1, 0.5, 0.1, 0.99, 0.02
FIRE_LEN = 8
# grains per block of the parallel sweeps (`run_steps`): the unit of the partial sums, so
# that the result does not depend on the number of threads
BLOCK = 64
# the parallel loop's slabs (ranges of grains in the engine's z-major cell order, the unit of
# work of a thread): at least this many blocks and this many cell layers (`slab_size`), so
# that a pair reaches at most the next slab (its pairs with the next slab are summed in a
# second sweep, even slabs, then odd ones)
SLAB_BLOCKS = 8
SLAB_LAYERS = 2.5
# per-block sums of `_own_forces` and `_kick_drift`: FIRE's power and norms, the diagnostics
_S_PW, _S_SV, _S_SF, _S_SW, _S_ST, _S_KE, _S_KER = 0, 1, 2, 3, 4, 5, 6
_S_FMAX, _S_VMAX, _S_DMAX, _S_LONELY, _S_FSUM, _S_NCONT = 7, 8, 9, 10, 11, 12
_S_LEN = 13

_JIT = {"cache": True, "fastmath": True, "error_model": "numpy", "boundscheck": False}


# ------------------------------------------------------------------ neighbour lists
@njit(**_JIT)
def cell_order(x, cell):
    """Indices that sort particles by cell (z-major), for memory locality."""
    n = x.shape[0]
    lo = np.empty(3)
    for k in range(3):
        lo[k] = x[:, k].min()
    key = np.empty(n, np.int64)
    nc = np.empty(3, np.int64)
    for k in range(3):
        nc[k] = int((x[:, k].max() - lo[k]) / cell) + 1
    for i in range(n):
        cx = int((x[i, 0] - lo[0]) / cell)
        cy = int((x[i, 1] - lo[1]) / cell)
        cz = int((x[i, 2] - lo[2]) / cell)
        key[i] = (cz * nc[1] + cy) * nc[0] + cx
    return np.argsort(key, kind="mergesort")


@njit(**_JIT)
def build_list(x, r, skin):
    """Half Verlet list (CSR): rows i hold every j > i with |x_j − x_i| < r_i + r_j + skin."""
    n = x.shape[0]
    rmax = 0.0
    for i in range(n):
        if r[i] > rmax:
            rmax = r[i]
    cell = 2.0 * rmax + skin
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = x[:, k].min()
        hi[k] = x[:, k].max()
    nc = np.empty(3, np.int64)
    for k in range(3):
        c = (hi[k] - lo[k]) / cell
        # stray grains far away: coarser cells, never too many (and no int overflow)
        nc[k] = 512 if c >= 511.0 else int(c) + 1
    cs = np.empty(3)
    for k in range(3):
        cs[k] = max(cell, (hi[k] - lo[k]) / nc[k] * (1 + 1e-12))
    ncell = nc[0] * nc[1] * nc[2]
    head = -np.ones(ncell, np.int64)
    nxt = np.empty(n, np.int64)
    ci = np.empty((n, 3), np.int64)
    for i in range(n - 1, -1, -1):
        for k in range(3):
            c = int((x[i, k] - lo[k]) / cs[k])
            if c >= nc[k]:
                c = nc[k] - 1
            ci[i, k] = c
        c = (ci[i, 2] * nc[1] + ci[i, 1]) * nc[0] + ci[i, 0]
        nxt[i] = head[c]
        head[c] = i
    cap = 16 * n + 16
    nbr = np.empty(cap, np.int64)
    off = np.zeros(n + 1, np.int64)
    m = 0
    for i in range(n):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        for dz in range(-1, 2):
            cz = ci[i, 2] + dz
            if cz < 0 or cz >= nc[2]:
                continue
            for dy in range(-1, 2):
                cy = ci[i, 1] + dy
                if cy < 0 or cy >= nc[1]:
                    continue
                for dx in range(-1, 2):
                    cx = ci[i, 0] + dx
                    if cx < 0 or cx >= nc[0]:
                        continue
                    j = head[(cz * nc[1] + cy) * nc[0] + cx]
                    while j >= 0:
                        if j > i:
                            d0 = x[j, 0] - xi0
                            d1 = x[j, 1] - xi1
                            d2 = x[j, 2] - xi2
                            rc = r[i] + r[j] + skin
                            if d0 * d0 + d1 * d1 + d2 * d2 < rc * rc:
                                if m >= cap:
                                    cap2 = cap * 2
                                    tmp = np.empty(cap2, np.int64)
                                    tmp[:m] = nbr[:m]
                                    nbr = tmp
                                    cap = cap2
                                nbr[m] = j
                                m += 1
                        j = nxt[j]
        # sort the row so that slots are ordered (deterministic, cache friendly)
        s = off[i]
        row = nbr[s:m]
        row.sort()
        off[i + 1] = m
    return off, nbr[:m].copy()


@njit(**_JIT)
def remap_history(old_off, old_nbr, old_hist, new_off, new_nbr):
    """History of the new slots: copied from the old slot of the same pair, zero if new."""
    n = new_off.shape[0] - 1
    hist = np.zeros((new_nbr.shape[0], 3))
    for i in range(n):
        a = old_off[i]
        b = old_off[i + 1]
        for s in range(new_off[i], new_off[i + 1]):
            j = new_nbr[s]
            # rows are sorted: binary search
            lo = a
            hi = b
            while lo < hi:
                mid = (lo + hi) // 2
                if old_nbr[mid] < j:
                    lo = mid + 1
                else:
                    hi = mid
            if lo < b and old_nbr[lo] == j:
                hist[s, 0] = old_hist[lo, 0]
                hist[s, 1] = old_hist[lo, 1]
                hist[s, 2] = old_hist[lo, 2]
    return hist


@njit(**_JIT)
def list_to_pairs(off, nbr, hist):
    """(i, j, ξ) of every slot with a non-zero history (the contacts carrying a spring)."""
    n = off.shape[0] - 1
    cnt = 0
    for s in range(nbr.shape[0]):
        if hist[s, 0] != 0.0 or hist[s, 1] != 0.0 or hist[s, 2] != 0.0:
            cnt += 1
    ii = np.empty(cnt, np.int64)
    jj = np.empty(cnt, np.int64)
    hh = np.empty((cnt, 3))
    c = 0
    for i in range(n):
        for s in range(off[i], off[i + 1]):
            if hist[s, 0] != 0.0 or hist[s, 1] != 0.0 or hist[s, 2] != 0.0:
                ii[c] = i
                jj[c] = nbr[s]
                hh[c] = hist[s]
                c += 1
    return ii, jj, hh


@njit(**_JIT)
def pairs_to_list(n, ii, jj, hh, off, nbr):
    """History of list slots from (i, j, ξ) triples with i < j (inverse of `list_to_pairs`)."""
    order = np.argsort(ii * n + jj)
    cnt = np.zeros(n + 1, np.int64)
    for k in range(ii.shape[0]):
        cnt[ii[k] + 1] += 1
    o2 = np.cumsum(cnt)
    nb2 = np.empty(ii.shape[0], np.int64)
    h2 = np.empty((ii.shape[0], 3))
    for k in range(order.shape[0]):
        q = order[k]
        nb2[k] = jj[q]
        h2[k] = hh[q]
    return remap_history(o2, nb2, h2, off, nbr)


# ------------------------------------------------------------------ the step loop
@njit(inline="always", **_JIT)
def _mindlin_coulomb(h0, h1, h2, n0, n1, n2, vt0, vt1, vt2, dt, kt, etat, fcrit):
    """One step of the Mindlin tangential spring with its Coulomb cap.

    The history (h0, h1, h2) is rotated into the current tangent plane keeping its magnitude,
    advanced by the tangential slip vt·dt; the force is −k_t h − η_t v_t, k_t = 8G*√(R*δ).
    If it exceeds ``fcrit`` = μ|F_n| the contact slides: the spring is rescaled to the cap and
    the force is the Coulomb force alone (no dashpot part, so no energy is stored from it).
    Returns the new history and the tangential force.
    """
    hn = h0 * n0 + h1 * n1 + h2 * n2
    if hn != 0.0:
        mag2 = h0 * h0 + h1 * h1 + h2 * h2
        h0 -= hn * n0
        h1 -= hn * n1
        h2 -= hn * n2
        new2 = h0 * h0 + h1 * h1 + h2 * h2
        if new2 > 0.0:
            sc = math.sqrt(mag2 / new2)
            h0 *= sc
            h1 *= sc
            h2 *= sc
    h0 += vt0 * dt
    h1 += vt1 * dt
    h2 += vt2 * dt
    fs2 = kt * kt * (h0 * h0 + h1 * h1 + h2 * h2)
    if fs2 > fcrit * fcrit or fcrit == 0.0:
        sc = fcrit / math.sqrt(fs2) if fs2 > 0.0 else 0.0
        h0 *= sc
        h1 *= sc
        h2 *= sc
        return h0, h1, h2, -kt * h0, -kt * h1, -kt * h2
    return h0, h1, h2, -kt * h0 - etat * vt0, -kt * h1 - etat * vt1, -kt * h2 - etat * vt2


@njit(inline="always", **_JIT)
def _pair_contact(ri, rj, mi, mj, d0, d1, d2, vi0, vi1, vi2, vj0, vj1, vj2, wi0, wi1, wi2,
                  wj0, wj1, wj2, h0, h1, h2, dt, Es, Gs, beta, gam_t, mu, mur, wroll):
    """The contact of grains i → j (``d`` = x_j − x_i; their radii, masses, velocities,
    angular velocities and the Mindlin history ``h`` of the pair): Hertz with its dashpot,
    Mindlin–Coulomb and rolling resistance, the one definition of the pair force law for
    both step loops (scalars only: array arguments of an inlined function cost reference
    counts at every call).

    Returns (touching, the new history (3; zero when apart), force on j (3; on i the
    opposite), torque on i (3), torque on j (3), Hertz part of F_n)."""
    rs = ri + rj
    dd = d0 * d0 + d1 * d1 + d2 * d2
    if dd >= rs * rs:
        return (False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    dist = math.sqrt(dd)
    inv = 1.0 / dist
    n0 = d0 * inv
    n1 = d1 * inv
    n2 = d2 * inv
    delta = rs - dist
    Rs = ri * rj / rs
    ms = mi * mj / (mi + mj)
    a = math.sqrt(Rs * delta)
    fne = 4.0 / 3.0 * Es * a * delta            # Hertz (contact_law.hertz_force)
    kn = 2.0 * Es * a                            # tangent stiffness
    etan = beta * math.sqrt(ms * kn)            # η_n = β √(m* k_n)
    ai = ri - 0.5 * delta
    aj = rj - 0.5 * delta
    # relative velocity of j's material w.r.t. i's at the contact:
    # v_j − v_i − (a_i ω_i + a_j ω_j) × n
    s0 = ai * wi0 + aj * wj0
    s1 = ai * wi1 + aj * wj1
    s2 = ai * wi2 + aj * wj2
    vr0 = vj0 - vi0 - (s1 * n2 - s2 * n1)
    vr1 = vj1 - vi1 - (s2 * n0 - s0 * n2)
    vr2 = vj2 - vi2 - (s0 * n1 - s1 * n0)
    vn = vr0 * n0 + vr1 * n1 + vr2 * n2
    vt0 = vr0 - vn * n0
    vt1 = vr1 - vn * n1
    vt2 = vr2 - vn * n2
    fn = fne - etan * vn
    h0, h1, h2, ft0, ft1, ft2 = _mindlin_coulomb(
        h0, h1, h2, n0, n1, n2, vt0, vt1, vt2, dt, 8.0 * Gs * a, gam_t * etan, mu * abs(fn))
    # torques: T_i = −a_i n × F_t, T_j = −a_j n × F_t
    c0 = n1 * ft2 - n2 * ft1
    c1 = n2 * ft0 - n0 * ft2
    c2 = n0 * ft1 - n1 * ft0
    ti0 = -ai * c0
    ti1 = -ai * c1
    ti2 = -ai * c2
    tj0 = -aj * c0
    tj1 = -aj * c1
    tj2 = -aj * c2
    if mur > 0.0:
        o0 = wi0 - wj0
        o1 = wi1 - wj1
        o2 = wi2 - wj2
        on_ = o0 * n0 + o1 * n1 + o2 * n2
        o0 -= on_ * n0
        o1 -= on_ * n1
        o2 -= on_ * n2
        on = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
        if on > 0.0:
            mr = mur * Rs * abs(fn) / max(on, wroll)
            ti0 -= mr * o0
            ti1 -= mr * o1
            ti2 -= mr * o2
            tj0 += mr * o0
            tj1 += mr * o1
            tj2 += mr * o2
    # force on j: F_n n + F_t
    return (True, h0, h1, h2, fn * n0 + ft0, fn * n1 + ft1, fn * n2 + ft2, ti0, ti1, ti2,
            tj0, tj1, tj2, fne)


@njit(**_JIT)
def _own_forces(lo, hi, b, f, t, x, v, w, r, m, inv_i, wtype, wpt, wnrm, wrad, wbody, whist,
                boff, bvel, P, dt, last, fout, bsum, bwf):
    """Grains lo … hi − 1: ``f[i]``, ``t[i]`` set to gravity, the global drag (relative to
    the container, body 0) and the walls (R* = r_i, m* = m_i; ``whist[i]`` advanced), the
    one definition of the wall force law for both step loops; the walls' reactions added to
    ``bwf[b]``; at the last step ``fout[i, 0]`` the walls touched, their Hertz forces and
    count added to ``bsum[b]``."""
    nw = wtype.shape[0]
    Esw = P[C.E_STAR_W]
    Gsw = P[C.G_STAR_W]
    betaw = P[C.BETA_W]
    gam_t = P[C.GAMMA_T]
    muw = P[C.MU_W]
    murw = P[C.MU_ROLL_W]
    gglob = P[C.GLOBAL_DAMP]
    grot = P[C.GLOBAL_DAMP_ROT]
    gx = P[C.GX]
    gy = P[C.GY]
    gz = P[C.GZ]
    wroll = P[C.ROLL_OMEGA]
    cvx = bvel[0, 0]
    cvy = bvel[0, 1]
    cvz = bvel[0, 2]
    fsum = 0.0
    ncont = 0.0
    for i in range(lo, hi):
        ri = r[i]
        mi = m[i]
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        wi0 = w[i, 0]
        wi1 = w[i, 1]
        wi2 = w[i, 2]
        fx = mi * gx - gglob * mi * (vi0 - cvx)
        fy = mi * gy - gglob * mi * (vi1 - cvy)
        fz = mi * gz - gglob * mi * (vi2 - cvz)
        if grot != 0.0:
            ii_ = 1.0 / inv_i[i]
            tx = -grot * ii_ * wi0
            ty = -grot * ii_ * wi1
            tz = -grot * ii_ * wi2
        else:
            tx = 0.0
            ty = 0.0
            tz = 0.0
        nc = 0.0
        for q in range(nw):
            bq = wbody[q]
            if wtype[q] == 0:
                n0 = wnrm[q, 0]
                n1 = wnrm[q, 1]
                n2 = wnrm[q, 2]
                gap = ((xi0 - wpt[q, 0] - boff[bq, 0]) * n0 + (xi1 - wpt[q, 1] - boff[bq, 1]) * n1
                       + (xi2 - wpt[q, 2] - boff[bq, 2]) * n2)
            else:
                dx_ = xi0 - wpt[q, 0] - boff[bq, 0]
                dy_ = xi1 - wpt[q, 1] - boff[bq, 1]
                rho2 = dx_ * dx_ + dy_ * dy_
                lim = wrad[q] - ri
                rho = 0.0
                if lim > 0.0 and rho2 < lim * lim:
                    gap = wrad[q]  # clear of the side wall: skip the square root
                else:
                    rho = math.sqrt(rho2)
                    gap = wrad[q] - rho
                n0 = 1.0
                n1 = 0.0
                n2 = 0.0
                if ri - gap > 0.0 and rho > 0.0:
                    n0 = -dx_ / rho
                    n1 = -dy_ / rho
            delta = ri - gap
            if delta <= 0.0:
                if whist[i, q, 0] != 0.0 or whist[i, q, 1] != 0.0 or whist[i, q, 2] != 0.0:
                    whist[i, q, 0] = 0.0
                    whist[i, q, 1] = 0.0
                    whist[i, q, 2] = 0.0
                continue
            a = math.sqrt(ri * delta)
            fne = 4.0 / 3.0 * Esw * a * delta          # Hertz (contact_law.hertz_force)
            kn = 2.0 * Esw * a                          # tangent stiffness
            etan = betaw * math.sqrt(mi * kn)          # η_n = β √(m* k_n)
            arm = ri - 0.5 * delta
            # grain material velocity at the contact minus the wall's: v − arm ω × n − v_w
            vr0 = vi0 - arm * (wi1 * n2 - wi2 * n1) - bvel[bq, 0]
            vr1 = vi1 - arm * (wi2 * n0 - wi0 * n2) - bvel[bq, 1]
            vr2 = vi2 - arm * (wi0 * n1 - wi1 * n0) - bvel[bq, 2]
            vn = vr0 * n0 + vr1 * n1 + vr2 * n2
            vt0 = vr0 - vn * n0
            vt1 = vr1 - vn * n1
            vt2 = vr2 - vn * n2
            fn = fne - etan * vn
            # Mindlin history: rotate into the tangent plane, keep the magnitude
            h0, h1, h2, ft0, ft1, ft2 = _mindlin_coulomb(
                whist[i, q, 0], whist[i, q, 1], whist[i, q, 2], n0, n1, n2,
                vt0, vt1, vt2, dt, 8.0 * Gsw * a, gam_t * etan, muw * abs(fn))
            whist[i, q, 0] = h0
            whist[i, q, 1] = h1
            whist[i, q, 2] = h2
            F0 = fn * n0 + ft0
            F1 = fn * n1 + ft1
            F2 = fn * n2 + ft2
            fx += F0
            fy += F1
            fz += F2
            bwf[b, q, 0] -= F0
            bwf[b, q, 1] -= F1
            bwf[b, q, 2] -= F2
            # torque on the grain: (−arm n) × F_t
            tx -= arm * (n1 * ft2 - n2 * ft1)
            ty -= arm * (n2 * ft0 - n0 * ft2)
            tz -= arm * (n0 * ft1 - n1 * ft0)
            if murw > 0.0:
                # rolling resistance: torque μ_r R* |F_n| against the rolling ω_t,
                # regularised below ω_c (viscous there: no chatter in explicit steps)
                wn = wi0 * n0 + wi1 * n1 + wi2 * n2
                o0 = wi0 - wn * n0
                o1 = wi1 - wn * n1
                o2 = wi2 - wn * n2
                on = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
                if on > 0.0:
                    mr = murw * ri * abs(fn) / max(on, wroll)
                    tx -= mr * o0
                    ty -= mr * o1
                    tz -= mr * o2
            nc += 1.0
            fsum += fne
        f[i, 0] = fx
        f[i, 1] = fy
        f[i, 2] = fz
        t[i, 0] = tx
        t[i, 1] = ty
        t[i, 2] = tz
        if last:
            fout[i, 0] = nc
            ncont += nc
    if last:
        bsum[b, _S_FSUM] += fsum
        bsum[b, _S_NCONT] += ncont


@njit(**_JIT)
def _kick_drift(lo, hi, b, f, t, x, v, w, m, inv_m, inv_i, x0, dt, kick, alpha, cv, cw, fon,
                local_damp, last, fout, bsum):
    """Grains lo … hi − 1, their forces and torques complete in ``f``, ``t``: kick (½ + ½),
    FIRE's mixing or Cundall's local damping, drift; FIRE's sums and the diagnostics (at
    the last step, with ``fout``; a grain with ``fout[i, 0]`` = 0 contacts counts as lonely)
    added to ``bsum[b]``. The one integration of both step loops."""
    pw = 0.0
    sv = 0.0
    sff = 0.0
    sw = 0.0
    st = 0.0
    ke = 0.0
    ker = 0.0
    fmax = bsum[b, _S_FMAX]
    vmax = bsum[b, _S_VMAX]
    dmax2 = bsum[b, _S_DMAX]
    lonely = 0.0
    for i in range(lo, hi):
        mi = m[i]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        wi0 = w[i, 0]
        wi1 = w[i, 1]
        wi2 = w[i, 2]
        fx = f[i, 0]
        fy = f[i, 1]
        fz = f[i, 2]
        tx = t[i, 0]
        ty = t[i, 1]
        tz = t[i, 2]
        im = inv_m[i]
        ii = inv_i[i]
        if last:
            # full-step velocities for the diagnostics: v(n) = v(n − ½) + ½ dt a(n)
            hk = kick - 0.5 * dt
            hv0 = vi0 + hk * fx * im
            hv1 = vi1 + hk * fy * im
            hv2 = vi2 + hk * fz * im
            hw0 = wi0 + hk * tx * ii
            hw1 = wi1 + hk * ty * ii
            hw2 = wi2 + hk * tz * ii
            sp = hv0 * hv0 + hv1 * hv1 + hv2 * hv2
            ke += 0.5 * mi * sp
            ker += 0.5 / ii * (hw0 * hw0 + hw1 * hw1 + hw2 * hw2)
            if sp > vmax:
                vmax = sp
            ff = fx * fx + fy * fy + fz * fz
            if ff > fmax:
                fmax = ff
            if fout[i, 0] == 0.0:
                lonely += 1.0
            fout[i, 0] = fx
            fout[i, 1] = fy
            fout[i, 2] = fz
            fout[i, 3] = tx
            fout[i, 4] = ty
            fout[i, 5] = tz
        if local_damp:
            # Cundall's local damping: each component's force reduced by α|F| against
            # its velocity (no drag on steady motion, none at rest)
            fx -= alpha * abs(fx) * ((vi0 > 0.0) - (vi0 < 0.0))
            fy -= alpha * abs(fy) * ((vi1 > 0.0) - (vi1 < 0.0))
            fz -= alpha * abs(fz) * ((vi2 > 0.0) - (vi2 < 0.0))
            tx -= alpha * abs(tx) * ((wi0 > 0.0) - (wi0 < 0.0))
            ty -= alpha * abs(ty) * ((wi1 > 0.0) - (wi1 < 0.0))
            tz -= alpha * abs(tz) * ((wi2 > 0.0) - (wi2 < 0.0))
        vi0 += kick * fx * im
        vi1 += kick * fy * im
        vi2 += kick * fz * im
        wi0 += kick * tx * ii
        wi1 += kick * ty * ii
        wi2 += kick * tz * ii
        if fon:
            pw += fx * vi0 + fy * vi1 + fz * vi2 + tx * wi0 + ty * wi1 + tz * wi2
            sv += vi0 * vi0 + vi1 * vi1 + vi2 * vi2
            sff += fx * fx + fy * fy + fz * fz
            sw += wi0 * wi0 + wi1 * wi1 + wi2 * wi2
            st += tx * tx + ty * ty + tz * tz
            a1 = 1.0 - alpha
            vi0 = a1 * vi0 + alpha * cv * fx
            vi1 = a1 * vi1 + alpha * cv * fy
            vi2 = a1 * vi2 + alpha * cv * fz
            wi0 = a1 * wi0 + alpha * cw * tx
            wi1 = a1 * wi1 + alpha * cw * ty
            wi2 = a1 * wi2 + alpha * cw * tz
        v[i, 0] = vi0
        v[i, 1] = vi1
        v[i, 2] = vi2
        w[i, 0] = wi0
        w[i, 1] = wi1
        w[i, 2] = wi2
        xi0 = x[i, 0] + dt * vi0
        xi1 = x[i, 1] + dt * vi1
        xi2 = x[i, 2] + dt * vi2
        x[i, 0] = xi0
        x[i, 1] = xi1
        x[i, 2] = xi2
        e0 = xi0 - x0[i, 0]
        e1 = xi1 - x0[i, 1]
        e2 = xi2 - x0[i, 2]
        e = e0 * e0 + e1 * e1 + e2 * e2
        if e > dmax2:
            dmax2 = e
    bsum[b, _S_PW] += pw
    bsum[b, _S_SV] += sv
    bsum[b, _S_SF] += sff
    bsum[b, _S_SW] += sw
    bsum[b, _S_ST] += st
    bsum[b, _S_KE] += ke
    bsum[b, _S_KER] += ker
    bsum[b, _S_FMAX] = fmax
    bsum[b, _S_VMAX] = vmax
    bsum[b, _S_DMAX] = dmax2
    bsum[b, _S_LONELY] += lonely


@njit(**_JIT)
def _single_pass(x, v, w, f, t, r, m, inv_m, inv_i, x0, off, nbr, hist, wtype, wpt,
                 wnrm, wrad, wbody, whist, boff, bvel, P, dt, kick, alpha, cv, cw, fon,
                 local_damp, last, fout, bsum, bwf):
    """One step, the pairs in a single pass over the half list (one thread): every grain's own
    forces (`_own_forces`), then row by row the pairs, each added to both grains' ``f``, ``t``
    at once (`_pair_rows`), then every grain moved (`_kick_drift`). The sums go to
    ``bsum[0]``, the wall forces to ``bwf[0]`` (a single block)."""
    n = x.shape[0]
    bsum[0, :] = 0.0
    bwf[0, :, :] = 0.0
    _own_forces(0, n, 0, f, t, x, v, w, r, m, inv_i, wtype, wpt, wnrm, wrad, wbody, whist,
                boff, bvel, P, dt, last, fout, bsum, bwf)
    fsum, ncont = _pair_rows(0, n, off[:n], off[1:], x, v, w, r, m, nbr, hist, P, dt, last,
                             f, t, fout)
    bsum[0, _S_FSUM] += fsum
    bsum[0, _S_NCONT] += ncont
    _kick_drift(0, n, 0, f, t, x, v, w, m, inv_m, inv_i, x0, dt, kick, alpha, cv, cw, fon,
                local_damp, last, fout, bsum)


def slab_size(x, r, skin):
    """Grains per slab of the parallel loop: ``SLAB_LAYERS`` layers of neighbour cells (the
    grains' z extent, 1st to 99th percentile, over the cell size 2 r_max + skin), in whole
    blocks, at least ``SLAB_BLOCKS`` of them."""
    n = x.shape[0]
    lo, hi = np.percentile(x[:, 2], [1.0, 99.0])
    layers = max(1.0, (hi - lo) / (2 * float(np.max(r)) + skin) + 1.0)
    want = SLAB_LAYERS * n / layers
    return BLOCK * max(SLAB_BLOCKS, int(math.ceil(want / BLOCK)))


@njit(**_JIT)
def slab_splits(off, nbr, slab):
    """Where each row of the half list leaves its slab (grains k·slab … (k + 1)·slab − 1):
    ``a[i]`` the first slot whose j lies beyond row i's slab, ``c[i]`` the first beyond the
    next one (rows are sorted). The parallel loop sums slots off[i] … a[i] − 1 by slab,
    a[i] … c[i] − 1 by pairs of slabs and c[i] … off[i + 1] − 1 (none in a sorted packing)
    in one sweep."""
    n = off.shape[0] - 1
    a = np.empty(n, np.int64)
    c = np.empty(n, np.int64)
    for i in range(n):
        k = i // slab
        s = off[i]
        e = off[i + 1]
        while s < e and nbr[s] < (k + 1) * slab:
            s += 1
        a[i] = s
        while s < e and nbr[s] < (k + 2) * slab:
            s += 1
        c[i] = s
    return a, c


@njit(**_JIT)
def _pair_rows(lo, hi, first, stop, x, v, w, r, m, nbr, hist, P, dt, last, f, t, fout):
    """Rows lo … hi − 1 of the half list, slots first[i] … stop[i] − 1: every contact by
    `_pair_contact` (``hist`` advanced), its force and torques added at once to both grains'
    ``f``, ``t`` (and counted in ``fout[:, 0]`` at the last step). Returns the sum of the
    Hertz forces and their count at the last step."""
    Es = P[C.E_STAR]
    Gs = P[C.G_STAR]
    beta = P[C.BETA]
    gam_t = P[C.GAMMA_T]
    mu = P[C.MU]
    mur = P[C.MU_ROLL]
    wroll = P[C.ROLL_OMEGA]
    fsum = 0.0
    ncont = 0.0
    for i in range(lo, hi):
        if first[i] >= stop[i]:
            continue
        ri = r[i]
        mi = m[i]
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        wi0 = w[i, 0]
        wi1 = w[i, 1]
        wi2 = w[i, 2]
        fx = 0.0
        fy = 0.0
        fz = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        for s in range(first[i], stop[i]):
            j = nbr[s]
            touch, h0, h1, h2, F0, F1, F2, ti0, ti1, ti2, tj0, tj1, tj2, fne = _pair_contact(
                ri, r[j], mi, m[j], x[j, 0] - xi0, x[j, 1] - xi1, x[j, 2] - xi2, vi0, vi1, vi2,
                v[j, 0], v[j, 1], v[j, 2], wi0, wi1, wi2, w[j, 0], w[j, 1], w[j, 2],
                hist[s, 0], hist[s, 1], hist[s, 2], dt, Es, Gs, beta, gam_t, mu, mur, wroll)
            hist[s, 0] = h0
            hist[s, 1] = h1
            hist[s, 2] = h2
            if not touch:
                continue
            if last:
                fsum += fne
                ncont += 1.0
                fout[i, 0] += 1.0
                fout[j, 0] += 1.0
            fx -= F0
            fy -= F1
            fz -= F2
            tx += ti0
            ty += ti1
            tz += ti2
            f[j, 0] += F0
            f[j, 1] += F1
            f[j, 2] += F2
            t[j, 0] += tj0
            t[j, 1] += tj1
            t[j, 2] += tj2
        f[i, 0] += fx
        f[i, 1] += fy
        f[i, 2] += fz
        t[i, 0] += tx
        t[i, 1] += ty
        t[i, 2] += tz
    return fsum, ncont


@njit(parallel=True, **_JIT)
def _slab_forces(nslab, slab, x, v, w, f, t, r, m, inv_i, off, sa, nbr, hist, wtype, wpt,
                 wnrm, wrad, wbody, whist, boff, bvel, P, dt, last, fout, bsum, bwf, bpair):
    """Sweep 1 of a parallel step, in parallel over slabs: each block's own forces
    (`_own_forces`, ``bsum``/``bwf`` reset first), then the pairs within the slab
    (`_pair_rows`, slots off[i] … sa[i] − 1); ``bpair[k]`` slab k's Hertz sum and count."""
    n = x.shape[0]
    for k in prange(nslab):
        lo = k * slab
        hi = min(n, lo + slab)
        for b in range(lo // BLOCK, (hi + BLOCK - 1) // BLOCK):
            bsum[b, :] = 0.0
            bwf[b, :, :] = 0.0
            _own_forces(b * BLOCK, min(n, (b + 1) * BLOCK), b, f, t, x, v, w, r, m, inv_i,
                        wtype, wpt, wnrm, wrad, wbody, whist, boff, bvel, P, dt, last, fout,
                        bsum, bwf)
        fsum, ncont = _pair_rows(lo, hi, off, sa, x, v, w, r, m, nbr, hist, P, dt, last, f, t,
                                 fout)
        bpair[k, 0] = fsum
        bpair[k, 1] = ncont


@njit(parallel=True, **_JIT)
def _slab_links(parity, nslab, slab, x, v, w, f, t, r, m, sa, sc, nbr, hist, P, dt, last,
                fout, bpair):
    """Sweep 2 (`parity` 0) or 3 (1) of a parallel step: the pairs between slab k and k + 1
    (slots sa[i] … sc[i] − 1 of slab k's rows) for k ≡ parity (mod 2), in parallel: each
    touches two slabs, no two of them the same; ``bpair[nslab + k]`` their sums."""
    n = x.shape[0]
    npairs = (nslab - parity) // 2
    for q in prange(npairs):
        k = parity + 2 * q
        lo = k * slab
        hi = min(n, lo + slab)
        fsum, ncont = _pair_rows(lo, hi, sa, sc, x, v, w, r, m, nbr, hist, P, dt, last, f, t,
                                 fout)
        bpair[nslab + k, 0] = fsum
        bpair[nslab + k, 1] = ncont


@njit(parallel=True, **_JIT)
def _kick_blocks(nblk, f, t, x, v, w, m, inv_m, inv_i, x0, dt, kick, alpha, cv, cw, fon,
                 local_damp, last, fout, bsum):
    """The last sweep of a parallel step: `_kick_drift` in parallel over blocks."""
    n = x.shape[0]
    for b in prange(nblk):
        _kick_drift(b * BLOCK, min(n, (b + 1) * BLOCK), b, f, t, x, v, w, m, inv_m, inv_i, x0,
                    dt, kick, alpha, cv, cw, fon, local_damp, last, fout, bsum)


@njit(**_JIT)
def run_steps(nsteps, x, v, w, f, t, r, m, inv_m, inv_i, x0, off, nbr, hist,
              wtype, wpt, wnrm, wrad, wbody, whist, boff, bvel, bkind, bmass, bfext, bdamp,
              series, P, first_kick, wf_now, wf_sum, diag, step0, fout, fire, parallel, slab):
    """Advance `nsteps` velocity-Verlet steps.

    With ``parallel`` False, each step computes every pair once in a single pass over the half
    list, adding it to both grains (`_single_pass`: one thread); with True, the same pass cut
    into slabs of `slab` grains (consecutive in the engine's z-major cell order, a multiple of
    ``BLOCK``: `slab_size`), in numba-parallel sweeps: each slab's own forces and inner pairs
    (`_slab_forces`), the pairs between even slabs and the next, then between odd ones and the
    next (`_slab_links`: no two slab pairs of a sweep share a grain), any pair reaching
    further in one serial sweep (none while the order is fresh), then the integration
    (`_kick_blocks`). Every grain sums its forces in the same order whatever the number of
    threads, and the global sums (FIRE's power and norms, the diagnostics, the wall forces)
    are summed per block of ``BLOCK`` grains, then over the blocks in order: the result does
    not depend on the number of threads, bit for bit. Both loops share the contact laws
    (`_pair_contact`, `_own_forces`) and the integration (`_kick_drift`) and differ only by
    round-off (the order of the sums). ``f`` and ``t`` receive each step's forces and torques.

    Returns (off, nbr, hist, n_rebuilds), n_rebuilds = −1 if a grain moved 1 000 skins since
    the last build (blown up: the steps stop there). ``diag`` (len ≥ 8) receives at the last step:
    0 kinetic energy (full step), 1 max unbalanced force |F_i| over grains, 2 sum of contact
    normal forces, 3 number of contacts (pairs + walls), 4 max speed, 5 max displacement since
    the last build, 6 rotational kinetic energy, 7 grains without any contact; ``fout``
    (n, 6) the force and torque on each grain at the last step (drag included).

    ``fire`` (len ``FIRE_LEN``): with ``fire[0]`` = 1 the steps are FIRE's (Bitzek et al.,
    PRL 97, 170201 (2006); the leapfrog form of Guénolé et al. 2020): after each kick the
    velocities are mixed towards the forces, v ← (1 − α) v + α |v|/|F| F (translations and
    rotations each with their own norms, those of the previous step), the step grows by
    ``FIRE_INC`` up to ``fire[4]`` after ``FIRE_NMIN`` steps of positive power P = F·v + T·ω,
    and a step with P ≤ 0 halves the step and stops every grain where it is. State kept in ``fire``: 1 α, 2 steps with P > 0, 3 current step, 4 largest
    step, 5 |v|/|F|, 6 |ω|/|T|, 7 number of stops. With ``fire[0]`` = 2 the steps are
    ordinary ones with Cundall's local damping instead (Cundall 1987; PFC's default α = 0.7 in
    ``fire[1]``): every force and torque component is reduced by α|F| against its velocity.
    """
    n = x.shape[0]
    nw = wtype.shape[0]
    nb = boff.shape[0]
    dt = P[C.DT]
    skin = P[C.SKIN]
    half_skin2 = 0.25 * skin * skin
    rebuilds = 0
    kick = first_kick
    nser = series.shape[0]
    fon = fire[0] == 1.0
    local_damp = fire[0] == 2.0
    if fon:
        dt = fire[3]
        kick = dt
    alpha = fire[1]
    cv = fire[5]
    cw = fire[6]
    nblk = (n + BLOCK - 1) // BLOCK if parallel else 1
    nslab = (n + slab - 1) // slab if parallel else 0
    bsum = np.zeros((nblk, _S_LEN))
    bwf = np.zeros((nblk, nw, 3))
    bpair = np.zeros((2 * nslab + 1, 2))
    if parallel:
        sa, sc = slab_splits(off, nbr, slab)
    else:
        sa = np.zeros(0, np.int64)
        sc = np.zeros(0, np.int64)
    for step in range(nsteps):
        last = step == nsteps - 1
        if parallel:
            _slab_forces(nslab, slab, x, v, w, f, t, r, m, inv_i, off, sa, nbr, hist, wtype,
                         wpt, wnrm, wrad, wbody, whist, boff, bvel, P, dt, last, fout, bsum,
                         bwf, bpair)
            for parity in range(2):
                _slab_links(parity, nslab, slab, x, v, w, f, t, r, m, sa, sc, nbr, hist, P,
                            dt, last, fout, bpair)
            fsum, ncont = _pair_rows(0, n, sc, off[1:], x, v, w, r, m, nbr, hist, P, dt,
                                     last, f, t, fout)
            bpair[2 * nslab, 0] = fsum
            bpair[2 * nslab, 1] = ncont
            _kick_blocks(nblk, f, t, x, v, w, m, inv_m, inv_i, x0, dt, kick, alpha, cv, cw,
                         fon, local_damp, last, fout, bsum)
        else:
            _single_pass(x, v, w, f, t, r, m, inv_m, inv_i, x0, off, nbr, hist, wtype,
                         wpt, wnrm, wrad, wbody, whist, boff, bvel, P, dt, kick, alpha, cv, cw,
                         fon, local_damp, last, fout, bsum, bwf)
        # ---------------- the global sums, block by block in order (deterministic)
        for k in range(_S_LEN):
            diag_acc = 0.0
            if k == _S_FMAX or k == _S_VMAX or k == _S_DMAX:
                for b in range(nblk):
                    if bsum[b, k] > diag_acc:
                        diag_acc = bsum[b, k]
            else:
                for b in range(nblk):
                    diag_acc += bsum[b, k]
            bsum[0, k] = diag_acc  # block 0 holds the total until the next sweep
        for q in range(nw):
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            for b in range(nblk):
                s0 += bwf[b, q, 0]
                s1 += bwf[b, q, 1]
                s2 += bwf[b, q, 2]
            wf_now[q, 0] = s0
            wf_now[q, 1] = s1
            wf_now[q, 2] = s2
            wf_sum[q, 0] += s0
            wf_sum[q, 1] += s1
            wf_sum[q, 2] += s2
        # ---------------- move the bodies
        for b in range(nb):
            if bkind[b] == 1:
                k = step0 + step + 1
                if k >= nser:
                    k = nser - 1
                for c in range(3):
                    boff[b, c] = series[k, b, c]
                    bvel[b, c] = series[k, b, 3 + c]
            elif bkind[b] == 2:
                fb = bfext[b]
                for q in range(nw):
                    if wbody[q] == b:
                        fb += wf_now[q, 2]
                fb -= bdamp[b] * bvel[b, 2]
                bvel[b, 2] += kick * fb / bmass[b]
                boff[b, 2] += dt * bvel[b, 2]
        if fon:
            sv = bsum[0, _S_SV]
            sff = bsum[0, _S_SF]
            sw = bsum[0, _S_SW]
            st = bsum[0, _S_ST]
            cv = math.sqrt(sv / sff) if sff > 0.0 else 0.0
            cw = math.sqrt(sw / st) if st > 0.0 else 0.0
            if bsum[0, _S_PW] > 0.0:
                fire[2] += 1.0
                if fire[2] > FIRE_NMIN:
                    dt = min(dt * FIRE_INC, fire[4])
                    alpha *= FIRE_FALPHA
            else:
                # stop every grain where it is: backing the positions up (FIRE 2.0) would
                # leave the Mindlin springs advanced by a slip that was undone
                for i in range(n):
                    for c in range(3):
                        v[i, c] = 0.0
                        w[i, c] = 0.0
                fire[2] = 0.0
                fire[7] += 1.0
                dt = max(dt * FIRE_DEC, FIRE_DTMIN * fire[4])
                alpha = FIRE_ALPHA
                cv = 0.0
                cw = 0.0
        kick = dt
        dmax2 = bsum[0, _S_DMAX]
        if last:
            fsum = bsum[0, _S_FSUM]
            ncont = bsum[0, _S_NCONT]
            for k in range(bpair.shape[0]):
                fsum += bpair[k, 0]
                ncont += bpair[k, 1]
            diag[0] = bsum[0, _S_KE]
            diag[1] = math.sqrt(bsum[0, _S_FMAX])
            diag[2] = fsum
            diag[3] = ncont
            diag[4] = math.sqrt(bsum[0, _S_VMAX])
            diag[5] = math.sqrt(dmax2)
            diag[6] = bsum[0, _S_KER]
            diag[7] = bsum[0, _S_LONELY]
        # ---------------- neighbour list: rebuild when a grain moved more than skin/2
        if dmax2 > half_skin2:
            if dmax2 > 1e6 * skin * skin:
                return off, nbr, hist, -1  # a grain moved 100 diameters: blown up (the caller raises)
            off2, nbr2 = build_list(x, r, skin)
            hist = remap_history(off, nbr, hist, off2, nbr2)
            off = off2
            nbr = nbr2
            if parallel:
                sa, sc = slab_splits(off, nbr, slab)
            for i in range(n):
                x0[i, 0] = x[i, 0]
                x0[i, 1] = x[i, 1]
                x0[i, 2] = x[i, 2]
            rebuilds += 1
    if fon:
        fire[1] = alpha
        fire[3] = dt
        fire[5] = cv
        fire[6] = cw
    return off, nbr, hist, rebuilds




@njit(**_JIT)
def contact_rates(x, r, m, inv_i, off, nbr, wtype, wpt, wnrm, wrad, wbody, boff,
                  Es, Gs, Esw, Gsw, mu, muw):
    """Per grain, the Gershgorin bound of its row of M⁻¹K at the current overlaps:
    (2/m_i) Σ_c (k_n + (1 + m_i a²/I_i) k_t), k_n = 2E*√(R*δ), k_t = 8G*√(R*δ) (k_t only with
    friction); its maximum bounds ω²_max of the contact network (`max_contact_rate`). Scaling
    a grain's mass and inertia by f divides its row by f (the bound holds for any masses)."""
    n = x.shape[0]
    nw = wtype.shape[0]
    acc = np.zeros(n)
    for i in range(n):
        ri = r[i]
        for q in range(nw):
            bq = wbody[q]
            if wtype[q] == 0:
                gap = ((x[i, 0] - wpt[q, 0] - boff[bq, 0]) * wnrm[q, 0]
                       + (x[i, 1] - wpt[q, 1] - boff[bq, 1]) * wnrm[q, 1]
                       + (x[i, 2] - wpt[q, 2] - boff[bq, 2]) * wnrm[q, 2])
            else:
                dx_ = x[i, 0] - wpt[q, 0] - boff[bq, 0]
                dy_ = x[i, 1] - wpt[q, 1] - boff[bq, 1]
                gap = wrad[q] - math.sqrt(dx_ * dx_ + dy_ * dy_)
            delta = ri - gap
            if delta > 0.0:
                a = math.sqrt(ri * delta)
                rot = 1.0 + m[i] * ri * ri * inv_i[i]
                acc[i] += 2.0 * Esw * a + (8.0 * Gsw * a * rot if muw > 0.0 else 0.0)
        for s in range(off[i], off[i + 1]):
            j = nbr[s]
            d0 = x[j, 0] - x[i, 0]
            d1 = x[j, 1] - x[i, 1]
            d2 = x[j, 2] - x[i, 2]
            rs = ri + r[j]
            dd = d0 * d0 + d1 * d1 + d2 * d2
            if dd >= rs * rs:
                continue
            delta = rs - math.sqrt(dd)
            a = math.sqrt(ri * r[j] / rs * delta)
            kn = 2.0 * Es * a
            kt = 8.0 * Gs * a if mu > 0.0 else 0.0
            acc[i] += kn + kt * (1.0 + m[i] * ri * ri * inv_i[i])
            acc[j] += kn + kt * (1.0 + m[j] * r[j] * r[j] * inv_i[j])
    for i in range(n):
        acc[i] *= 2.0 / m[i]
    return acc


@njit(**_JIT)
def max_contact_rate(x, r, m, inv_i, off, nbr, wtype, wpt, wnrm, wrad, wbody, boff,
                     Es, Gs, Esw, Gsw, mu, muw):
    """An upper bound of ω²_max, the largest squared angular frequency of the contact network
    at the current overlaps: the largest of `contact_rates`. FIRE's largest stable step
    follows from it (leapfrog: ω dt < 2)."""
    return contact_rates(x, r, m, inv_i, off, nbr, wtype, wpt, wnrm, wrad, wbody, boff,
                         Es, Gs, Esw, Gsw, mu, muw).max()
