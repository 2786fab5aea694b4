"""The compiled kernels of :mod:`.ik_jit` (numba, imported here at module level so that
``cache=True`` can store them on disk; :func:`ik_jit.kernels` imports this module only when numba is
installed). Revolute chains only; see :mod:`.ik_jit` for the conventions."""

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def fk_into(w, pt, MR, Mp, q, R, p, ws, a):
    """Tip rotation R (3, 3), position p (3,), each joint's axis ws (n, 3) and point a (n, 3) at q
    (no allocation: the frame so far is held in scalars)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    px, py, pz = 0.0, 0.0, 0.0
    for i in range(q.shape[0]):
        x, y, z = w[i, 0], w[i, 1], w[i, 2]
        u0, u1, u2 = pt[i, 0], pt[i, 1], pt[i, 2]
        ws[i, 0] = r00 * x + r01 * y + r02 * z
        ws[i, 1] = r10 * x + r11 * y + r12 * z
        ws[i, 2] = r20 * x + r21 * y + r22 * z
        a0 = r00 * u0 + r01 * u1 + r02 * u2 + px
        a1 = r10 * u0 + r11 * u1 + r12 * u2 + py
        a2 = r20 * u0 + r21 * u1 + r22 * u2 + pz
        a[i, 0], a[i, 1], a[i, 2] = a0, a1, a2
        s, c = np.sin(q[i]), 1.0 - np.cos(q[i])
        # E = I + s W + c W^2, W = [w]x, W^2 = w w^T - I (unit w)
        e00, e11, e22 = 1.0 + c * (x * x - 1.0), 1.0 + c * (y * y - 1.0), 1.0 + c * (z * z - 1.0)
        e01, e10 = -s * z + c * x * y, s * z + c * x * y
        e02, e20 = s * y + c * x * z, -s * y + c * x * z
        e12, e21 = -s * x + c * y * z, s * x + c * y * z
        n00, n01, n02 = r00 * e00 + r01 * e10 + r02 * e20, r00 * e01 + r01 * e11 + r02 * e21, r00 * e02 + r01 * e12 + r02 * e22
        n10, n11, n12 = r10 * e00 + r11 * e10 + r12 * e20, r10 * e01 + r11 * e11 + r12 * e21, r10 * e02 + r11 * e12 + r12 * e22
        n20, n21, n22 = r20 * e00 + r21 * e10 + r22 * e20, r20 * e01 + r21 * e11 + r22 * e21, r20 * e02 + r21 * e12 + r22 * e22
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = n00, n01, n02, n10, n11, n12, n20, n21, n22
        # the frame turns about the joint's point: p <- a - R E pt
        px = a0 - (r00 * u0 + r01 * u1 + r02 * u2)
        py = a1 - (r10 * u0 + r11 * u1 + r12 * u2)
        pz = a2 - (r20 * u0 + r21 * u1 + r22 * u2)
    for k in range(3):
        R[0, k] = r00 * MR[0, k] + r01 * MR[1, k] + r02 * MR[2, k]
        R[1, k] = r10 * MR[0, k] + r11 * MR[1, k] + r12 * MR[2, k]
        R[2, k] = r20 * MR[0, k] + r21 * MR[1, k] + r22 * MR[2, k]
    p[0] = r00 * Mp[0] + r01 * Mp[1] + r02 * Mp[2] + px
    p[1] = r10 * Mp[0] + r11 * Mp[1] + r12 * Mp[2] + py
    p[2] = r20 * Mp[0] + r21 * Mp[1] + r22 * Mp[2] + pz


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def log_error(R_t, p_t, R, p, e):
    """e[:3] = log(R_t R^T) (as se3.so3_log: accurate near 0 and near pi), e[3:] = p_t - p."""
    d00 = R_t[0, 0] * R[0, 0] + R_t[0, 1] * R[0, 1] + R_t[0, 2] * R[0, 2]
    d11 = R_t[1, 0] * R[1, 0] + R_t[1, 1] * R[1, 1] + R_t[1, 2] * R[1, 2]
    d22 = R_t[2, 0] * R[2, 0] + R_t[2, 1] * R[2, 1] + R_t[2, 2] * R[2, 2]
    d01 = R_t[0, 0] * R[1, 0] + R_t[0, 1] * R[1, 1] + R_t[0, 2] * R[1, 2]
    d10 = R_t[1, 0] * R[0, 0] + R_t[1, 1] * R[0, 1] + R_t[1, 2] * R[0, 2]
    d02 = R_t[0, 0] * R[2, 0] + R_t[0, 1] * R[2, 1] + R_t[0, 2] * R[2, 2]
    d20 = R_t[2, 0] * R[0, 0] + R_t[2, 1] * R[0, 1] + R_t[2, 2] * R[0, 2]
    d12 = R_t[1, 0] * R[2, 0] + R_t[1, 1] * R[2, 1] + R_t[1, 2] * R[2, 2]
    d21 = R_t[2, 0] * R[1, 0] + R_t[2, 1] * R[1, 1] + R_t[2, 2] * R[1, 2]
    v0, v1, v2 = d21 - d12, d02 - d20, d10 - d01
    c = min(1.0, max(-1.0, (d00 + d11 + d22 - 1.0) / 2.0))
    sn = 0.5 * np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    th = np.arctan2(sn, c)
    if th < 1e-4:
        f = 0.5 * (1.0 + th * th / 6.0)
    else:
        f = th / (2.0 * (sn if sn > 0 else 1.0))
    e[0], e[1], e[2] = v0 * f, v1 * f, v2 * f
    if np.pi - th < 1e-2:  # the axis from the symmetric part's column of largest diagonal, signed by v
        D = np.array([[d00, d01, d02], [d10, d11, d12], [d20, d21, d22]])
        k = 0
        for j in range(1, 3):
            if D[j, j] > D[k, k]:
                k = j
        ax = np.empty(3)
        for r in range(3):
            ax[r] = (0.5 * (D[r, k] + D[k, r]) - (c if r == k else 0.0)) / (1.0 - c)
        sc = np.sqrt(max(ax[k], 1e-300))
        nrm = 0.0
        for r in range(3):
            ax[r] /= sc
            nrm += ax[r] * ax[r]
        nrm = np.sqrt(nrm)
        sg = -1.0 if ax[0] * v0 + ax[1] * v1 + ax[2] * v2 < 0 else 1.0
        for r in range(3):
            e[r] = sg * ax[r] / nrm * th
    e[3], e[4], e[5] = p_t[0] - p[0], p_t[1] - p[1], p_t[2] - p[2]


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def column(ws, a, p, wrot, i):
    """Column i of the Jacobian of the tip point p (3,), rows (wrot * omega, v): (wrot * w_i,
    w_i x (p - a_i)), from joint i's axis ws[i] and point a[i] (the solver's and the test's one code)."""
    dx, dy, dz = p[0] - a[i, 0], p[1] - a[i, 1], p[2] - a[i, 2]
    x, y, z = ws[i, 0], ws[i, 1], ws[i, 2]
    return wrot * x, wrot * y, wrot * z, y * dz - z * dy, z * dx - x * dz, x * dy - y * dx


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def tip_jacobian(ws, a, p, wrot, J):
    """J (6, n): the Jacobian of the tip point p (3,) from each joint's axis ws (n, 3) and point
    a (n, 3), rows (wrot * omega, v), by :func:`column`."""
    for i in range(ws.shape[0]):
        J[0, i], J[1, i], J[2, i], J[3, i], J[4, i], J[5, i] = column(ws, a, p, wrot, i)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def step(ws, a, p, e, lam, wrot, dq):
    """The damped least-squares step dq (n,) for the weighted error (rot * wrot, pos):
    J^T (J J^T + lam I)^-1 e with J (6, n) the weighted tip Jacobian, rows (omega, v). The 6 x 6
    system is held in scalars and solved by an unrolled L D L^T factorisation (arrays passed in
    would have to be reloaded after every store: 4x slower)."""
    n = ws.shape[0]
    # A = J J^T + lam I accumulated column by column in scalars (a_rc, r >= c)
    a00 = 0.0
    a10, a11 = 0.0, 0.0
    a20, a21, a22 = 0.0, 0.0, 0.0
    a30, a31, a32, a33 = 0.0, 0.0, 0.0, 0.0
    a40, a41, a42, a43, a44 = 0.0, 0.0, 0.0, 0.0, 0.0
    a50, a51, a52, a53, a54, a55 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for i in range(n):
        j0, j1, j2, j3, j4, j5 = column(ws, a, p, wrot, i)
        a00 = a00 + j0 * j0
        a10, a11 = a10 + j1 * j0, a11 + j1 * j1
        a20, a21, a22 = a20 + j2 * j0, a21 + j2 * j1, a22 + j2 * j2
        a30, a31, a32, a33 = a30 + j3 * j0, a31 + j3 * j1, a32 + j3 * j2, a33 + j3 * j3
        a40, a41, a42, a43, a44 = a40 + j4 * j0, a41 + j4 * j1, a42 + j4 * j2, a43 + j4 * j3, a44 + j4 * j4
        a50, a51, a52, a53, a54, a55 = a50 + j5 * j0, a51 + j5 * j1, a52 + j5 * j2, a53 + j5 * j3, a54 + j5 * j4, a55 + j5 * j5
    a00, a11, a22, a33, a44, a55 = a00 + lam, a11 + lam, a22 + lam, a33 + lam, a44 + lam, a55 + lam
    # A = L D L^T (unit lower L, l_rc), unrolled
    d0 = a00
    i0 = 1.0 / d0
    l10 = a10 * i0
    l20 = a20 * i0
    l30 = a30 * i0
    l40 = a40 * i0
    l50 = a50 * i0
    d1 = a11 - l10 * l10 * d0
    i1 = 1.0 / d1
    l21 = (a21 - l20 * l10 * d0) * i1
    l31 = (a31 - l30 * l10 * d0) * i1
    l41 = (a41 - l40 * l10 * d0) * i1
    l51 = (a51 - l50 * l10 * d0) * i1
    d2 = a22 - l20 * l20 * d0 - l21 * l21 * d1
    i2 = 1.0 / d2
    l32 = (a32 - l30 * l20 * d0 - l31 * l21 * d1) * i2
    l42 = (a42 - l40 * l20 * d0 - l41 * l21 * d1) * i2
    l52 = (a52 - l50 * l20 * d0 - l51 * l21 * d1) * i2
    d3 = a33 - l30 * l30 * d0 - l31 * l31 * d1 - l32 * l32 * d2
    i3 = 1.0 / d3
    l43 = (a43 - l40 * l30 * d0 - l41 * l31 * d1 - l42 * l32 * d2) * i3
    l53 = (a53 - l50 * l30 * d0 - l51 * l31 * d1 - l52 * l32 * d2) * i3
    d4 = a44 - l40 * l40 * d0 - l41 * l41 * d1 - l42 * l42 * d2 - l43 * l43 * d3
    i4 = 1.0 / d4
    l54 = (a54 - l50 * l40 * d0 - l51 * l41 * d1 - l52 * l42 * d2 - l53 * l43 * d3) * i4
    d5 = a55 - l50 * l50 * d0 - l51 * l51 * d1 - l52 * l52 * d2 - l53 * l53 * d3 - l54 * l54 * d4
    # forward (L z = b), diagonal, back (L^T y = z); b is the weighted error
    z0 = wrot * e[0]
    z1 = wrot * e[1] - l10 * z0
    z2 = wrot * e[2] - l20 * z0 - l21 * z1
    z3 = e[3] - l30 * z0 - l31 * z1 - l32 * z2
    z4 = e[4] - l40 * z0 - l41 * z1 - l42 * z2 - l43 * z3
    z5 = e[5] - l50 * z0 - l51 * z1 - l52 * z2 - l53 * z3 - l54 * z4
    y5 = z5 / d5
    y4 = z4 * i4 - l54 * y5
    y3 = z3 * i3 - l43 * y4 - l53 * y5
    y2 = z2 * i2 - l32 * y3 - l42 * y4 - l52 * y5
    y1 = z1 * i1 - l21 * y2 - l31 * y3 - l41 * y4 - l51 * y5
    y0 = z0 * i0 - l10 * y1 - l20 * y2 - l30 * y3 - l40 * y4 - l50 * y5
    # dq = J^T y
    for i in range(n):
        j0, j1, j2, j3, j4, j5 = column(ws, a, p, wrot, i)
        dq[i] = j0 * y0 + j1 * y1 + j2 * y2 + j3 * y3 + j4 * y4 + j5 * y5



@njit(cache=True, error_model="numpy", fastmath={"contract"})
def workspace(n, max_iters):
    """The arrays one LM run works in (allocated once per kernel call, not per iteration)."""
    return (np.empty(n), np.empty((3, 3)), np.empty(3), np.empty((n, 3)), np.empty((n, 3)),
            np.empty(n), np.empty((3, 3)), np.empty(3), np.empty((n, 3)), np.empty((n, 3)),
            np.empty(6), np.empty(6), np.empty(n), np.empty(max_iters + 1))


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _cost(e, w2):
    return w2 * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) + e[3] * e[3] + e[4] * e[4] + e[5] * e[5]


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def lm(w, pt, MR, Mp, lower, upper, R_t, p_t, q0, max_iters, max_step, wrot, single,
       done_cost, done_pos2, done_rot2, ab_it, ab_lag, ab_ratio, ab_cost, q_out, e_out, wk):
    """One Levenberg-Marquardt run from q0 towards (R_t, p_t); q_out, e_out take the best joints
    and their error (rot, pos); ``wk`` from :func:`workspace`. ``single``: PinocchioArm.solve's rules
    (done when position and rotation are each within done_pos2 / done_rot2 (squared), given up by
    the ab_* rule, stopped once lam passes 1e6); else solve_batch's (done below done_cost, stalled
    when a kept step lowers the cost by less than 0.1 %, stopped once lam reaches 1e6)."""
    q, R, p, ws, a, qn, Rn, pn, wn, an, e, en, dq, hist = wk
    n = q0.shape[0]
    for i in range(n):
        q[i] = min(max(q0[i], lower[i]), upper[i])
    fk_into(w, pt, MR, Mp, q, R, p, ws, a)
    log_error(R_t, p_t, R, p, e)
    w2 = wrot * wrot
    c = _cost(e, w2)
    lam = 1e-3
    hist[0] = c
    for it in range(max_iters):
        if single:
            if (e[3] * e[3] + e[4] * e[4] + e[5] * e[5] < done_pos2
                    and e[0] * e[0] + e[1] * e[1] + e[2] * e[2] < done_rot2):
                break
            if ab_it >= 0 and it >= ab_it and c > ab_cost and c > ab_ratio * hist[it - ab_lag]:
                break  # not converging: the next seed is cheaper than the rest of this one
        elif not (c > done_cost and lam < 1e6):
            break
        step(ws, a, p, e, lam, wrot, dq)
        big = 0.0
        for i in range(n):
            big = max(big, abs(dq[i]))
        sc = max_step / big if big > max_step else 1.0
        for i in range(n):
            qn[i] = min(max(q[i] + dq[i] * sc, lower[i]), upper[i])
        fk_into(w, pt, MR, Mp, qn, Rn, pn, wn, an)
        log_error(R_t, p_t, Rn, pn, en)
        cn = _cost(en, w2)
        if cn < c:
            stalled = cn > 0.999 * c
            q[:] = qn
            R[:, :] = Rn
            p[:] = pn
            ws[:, :] = wn
            a[:, :] = an
            e[:] = en
            c = cn
            lam = max(lam * 0.3, 1e-7)
            if stalled and not single:
                break
        else:
            lam *= 10.0
            if single and lam > 1e6:
                break
        hist[it + 1] = c
    q_out[:] = q
    e_out[:] = e


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def first_success(w, pt, MR, Mp, lower, upper, R_t, p_t, seeds, max_iters, max_step, wrot,
                  done_pos2, done_rot2, tol_pos2, tol_rot2, ab_it, ab_lag, ab_ratio, ab_cost, q_out, e_out):
    """LM (single rules) from each seed (k, n) in turn; the index of the first whose answer is
    within tol_pos2 / tol_rot2 (squared), or -1 (q_out, e_out then the last seed's answer)."""
    wk = workspace(seeds.shape[1], max_iters)
    for j in range(seeds.shape[0]):
        lm(w, pt, MR, Mp, lower, upper, R_t, p_t, seeds[j], max_iters, max_step, wrot, True,
           0.0, done_pos2, done_rot2, ab_it, ab_lag, ab_ratio, ab_cost, q_out, e_out, wk)
        if (e_out[3] * e_out[3] + e_out[4] * e_out[4] + e_out[5] * e_out[5] <= tol_pos2
                and e_out[0] * e_out[0] + e_out[1] * e_out[1] + e_out[2] * e_out[2] <= tol_rot2):
            return j
    return -1


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def solve_rows(w, pt, MR, Mp, lower, upper, R_t, p_t, Q0, max_iters, max_step, wrot, done_cost, Q, pe, re):
    """LM (batch rules) for each row: targets R_t (N, 3, 3), p_t (N, 3), seeds Q0 (N, n); joints
    Q (N, n), position and rotation errors pe, re (N,)."""
    e = np.empty(6)
    wk = workspace(Q0.shape[1], max_iters)
    for k in range(Q0.shape[0]):
        lm(w, pt, MR, Mp, lower, upper, R_t[k], p_t[k], Q0[k], max_iters, max_step, wrot, False,
           done_cost, 0.0, 0.0, -1, 1, 0.0, 0.0, Q[k], e, wk)
        pe[k] = np.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])
        re[k] = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def fk_jacobian(w, pt, MR, Mp, q, J):
    """T (4, 4) at q (n,) and the tip Jacobian J (6, n), rows (omega, v of the tip point): the same
    code as the LM's (fk_into, tip_jacobian), so testing these tests the solver's."""
    n = q.shape[0]
    R, p = np.empty((3, 3)), np.empty(3)
    ws, a = np.empty((n, 3)), np.empty((n, 3))
    fk_into(w, pt, MR, Mp, q, R, p, ws, a)
    tip_jacobian(ws, a, p, 1.0, J)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T
