"""Numba kernel of the pop check (BodySpeech §3.2.1 blends, Wang & Bodenheimer 2008).

``safe_blends`` renders every transition's start–end blend exactly as
:mod:`cgvr.gesture.synth` does (slerp of each joint between the previous clip's last frames and
the next clip's first ones, smoothstep weights, the next root continuing from the previous) but
only for the joints between the root and the hands, and stops at the first frame whose hand
speed exceeds the bound; then tries the next (longer, or padded) blend. Compiled once and cached
(``cache=True``: beside the source, or in the user's cache where that is not writable).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _slerp(a: np.ndarray, b: np.ndarray, t: float, out: np.ndarray) -> None:
    na = np.sqrt(a[0] ** 2 + a[1] ** 2 + a[2] ** 2 + a[3] ** 2)
    nb = np.sqrt(b[0] ** 2 + b[1] ** 2 + b[2] ** 2 + b[3] ** 2)
    dot = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]) / (na * nb)
    sgn = 1.0
    if dot < 0.0:
        sgn = -1.0
        dot = -dot
    dot = min(dot, 1.0)
    theta = np.arccos(dot)
    s = np.sin(theta)
    if s < 1e-9:
        wa, wb = 1.0 - t, t
    else:
        wa, wb = np.sin((1.0 - t) * theta) / s, np.sin(t * theta) / s
    wb *= sgn
    n = 0.0
    for c in range(4):
        out[c] = wa * a[c] / na + wb * b[c] / nb
        n += out[c] * out[c]
    n = np.sqrt(n)
    for c in range(4):
        out[c] /= n


@numba.njit(cache=True, inline="always")
def _sample(rot: np.ndarray, x: float, j: int, tmp: np.ndarray, out: np.ndarray) -> None:
    """Joint ``j`` at fractional frame ``x``: normalized lerp of the two neighbouring frames
    (one frame apart the arc is tiny: the same as slerp to well below a micro-radian)."""
    i0 = int(np.floor(x))
    f = x - i0
    i1 = i0 + 1 if f > 0.0 else i0
    a = rot[i0, j]
    b = rot[i1, j]
    sgn = 1.0 if a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] >= 0.0 else -1.0
    n = 0.0
    for c in range(4):
        out[c] = (1.0 - f) * a[c] + f * sgn * b[c]
        n += out[c] * out[c]
    n = np.sqrt(n)
    for c in range(4):
        out[c] /= n


@numba.njit(cache=True)
def _peak_exceeds(
    rot: np.ndarray,
    root: np.ndarray,
    offsets: np.ndarray,
    parents: np.ndarray,
    hands: np.ndarray,
    a_lo: int,
    a_hi: int,
    b_lo: int,
    b_hi: int,
    length: int,
    pad: int,
    omega: float,
    phase: float,
    a_static: bool,
    v_max: float,
    fps: float,
) -> bool:
    nc = rot.shape[1]
    nh = hands.shape[0]
    qa = np.empty(4)
    qb = np.empty(4)
    q = np.empty(4)
    tmp = np.empty(4)
    wr = np.empty((nc, 3, 3))
    wt = np.empty((nc, 3))
    prev = np.empty((nh, 3))
    shift0 = 0.0
    shift2 = 0.0
    for k in range(length + 2):
        u = k - 1
        xa = a_hi - 1.0 if a_static else min(max(a_hi - (length - u) * omega, a_lo), a_hi - 1)
        xb = min(max(b_lo + max(u - pad + phase, 0.0) * omega, b_lo), b_hi - 1)
        uu = min(max((u + 1.0) / (length + 1.0), 0.0), 1.0)
        al = uu * uu * (3.0 - 2.0 * uu)
        # root positions (linear between frames), the next clip's xz continuing from u = 0
        ia, ib = int(np.floor(xa)), int(np.floor(xb))
        fa, fb = xa - ia, xb - ib
        ja = ia + 1 if fa > 0.0 else ia
        jb = ib + 1 if fb > 0.0 else ib
        if u == 0:
            shift0 = ((1 - fa) * root[ia, 0] + fa * root[ja, 0]) - (
                (1 - fb) * root[ib, 0] + fb * root[jb, 0]
            )
            shift2 = ((1 - fa) * root[ia, 2] + fa * root[ja, 2]) - (
                (1 - fb) * root[ib, 2] + fb * root[jb, 2]
            )
        for d in range(3):
            ra = (1 - fa) * root[ia, d] + fa * root[ja, d]
            rb = (1 - fb) * root[ib, d] + fb * root[jb, d]
            if d == 0:
                rb += shift0
            elif d == 2:
                rb += shift2
            wt[0, d] = (1 - al) * ra + al * rb
        for c in range(nc):
            _sample(rot, xa, c, tmp, qa)
            _sample(rot, xb, c, tmp, qb)
            _slerp(qa, qb, al, q)
            x, y, z, w = q[0], q[1], q[2], q[3]
            m00 = 1 - 2 * (y * y + z * z)
            m01 = 2 * (x * y - z * w)
            m02 = 2 * (x * z + y * w)
            m10 = 2 * (x * y + z * w)
            m11 = 1 - 2 * (x * x + z * z)
            m12 = 2 * (y * z - x * w)
            m20 = 2 * (x * z - y * w)
            m21 = 2 * (y * z + x * w)
            m22 = 1 - 2 * (x * x + y * y)
            p = parents[c]
            if p < 0:
                wr[c, 0, 0], wr[c, 0, 1], wr[c, 0, 2] = m00, m01, m02
                wr[c, 1, 0], wr[c, 1, 1], wr[c, 1, 2] = m10, m11, m12
                wr[c, 2, 0], wr[c, 2, 1], wr[c, 2, 2] = m20, m21, m22
                continue
            for r in range(3):
                wt[c, r] = (
                    wt[p, r]
                    + wr[p, r, 0] * offsets[c, 0]
                    + wr[p, r, 1] * offsets[c, 1]
                    + wr[p, r, 2] * offsets[c, 2]
                )
                p0, p1, p2 = wr[p, r, 0], wr[p, r, 1], wr[p, r, 2]
                wr[c, r, 0] = p0 * m00 + p1 * m10 + p2 * m20
                wr[c, r, 1] = p0 * m01 + p1 * m11 + p2 * m21
                wr[c, r, 2] = p0 * m02 + p1 * m12 + p2 * m22
        for h in range(nh):
            c = hands[h]
            if k > 0:
                dx = wt[c, 0] - prev[h, 0]
                dy = wt[c, 1] - prev[h, 1]
                dz = wt[c, 2] - prev[h, 2]
                if np.sqrt(dx * dx + dy * dy + dz * dz) * fps > v_max:
                    return True
            prev[h, 0], prev[h, 1], prev[h, 2] = wt[c, 0], wt[c, 1], wt[c, 2]
    return False


@numba.njit(cache=True, parallel=True)
def safe_blends(
    rot: np.ndarray,
    root: np.ndarray,
    offsets: np.ndarray,
    parents: np.ndarray,
    hands: np.ndarray,
    a_lo: np.ndarray,
    a_hi: np.ndarray,
    b_lo: np.ndarray,
    b_hi: np.ndarray,
    blend: np.ndarray,
    half_lead: np.ndarray,
    l_max: int,
    step: int,
    omegas: np.ndarray,
    phases: np.ndarray,
    statics: np.ndarray,
    v_max: float,
    fps: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per edge the first pop-free ``(L, pad)``: L from the optimal length up in ``step``s with
    the next clip moving in at most ``half_lead`` frames, then the same lengths with pad = L.
    Each is rendered in every case ``(omegas[k], phases[k], statics[k])`` — playback speed, the
    sub-frame phase of the next clip's start (it starts between output frames), and whether the
    previous clip plays through the window or is held at its last pose — and must pass all."""
    n = blend.shape[0]
    out_l = blend.copy()
    out_p = np.maximum(blend - half_lead, 0)
    safe = np.zeros(n, dtype=np.bool_)
    for e in numba.prange(n):
        for full in range(2):
            length = blend[e]
            while length <= l_max and not safe[e]:
                pad = length if full == 1 else max(length - half_lead[e], 0)
                ok = True
                for o in range(omegas.shape[0]):
                    if _peak_exceeds(
                        rot, root, offsets, parents, hands, a_lo[e], a_hi[e], b_lo[e],
                        b_hi[e], length, pad, omegas[o], phases[o], statics[o], v_max, fps,
                    ):  # fmt: skip
                        ok = False
                        break
                if ok:
                    safe[e] = True
                    out_l[e] = length
                    out_p[e] = pad
                length += step
            if safe[e]:
                break
    return out_l, out_p, safe
