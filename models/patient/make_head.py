"""Generate the simulated patient's head: face mesh, hair mesh, face texture, blendshapes, MJCF.

    python models/patient/make_head.py

rewrites, deterministically (numpy only, no downloads), the files beside this script:

* ``head.obj``        face/head skin mesh (with texture coordinates), one closed-top grid
* ``hair.obj``        hair cap mesh
* ``face.png``        skin detail texture (white = plain skin; brows, lips, lash lines darker).
                      The skin material's rgba multiplies it, so one texture serves every skin tone.
* ``blendshapes.npz`` ``V0`` (N, 3) rest vertices in the file's order and frame, ``faces`` (M, 3)
                      triangles, ``names`` (K,) ARKit names and ``deltas`` (K, N, 3) float32.
* ``patient.xml``     the MJCF model of the seated patient (head, eyes, neck, torso)

Head frame: origin at the midpoint between the eye centres, -x forward (the patient faces -x),
+z up, +y to the patient's right (so the patient's LEFT eye sits at y < 0).

Construction: every vertex lies on a ray from an inner axis (horizontal rays from a vertical
axis behind the eyes, tilting up into a spherical cap over the crown). The head surface is the
zero set of a smooth signed-distance function (smooth unions of ellipsoids and capsules for
skull, face, jaw, chin, neck, nose, brow ridge, cheeks, lips, ear roots; eye sockets carved;
eyelid spheres around the eyeballs), found along each ray by bisection. The ears are separate
closed shells appended to the same mesh (``ear_mesh``); the hair follows a hairline around them. Rows are dense across the eyes
and mouth; rows near the eyes are warped so grid rows follow the lid margins, which lets the
eyelid shapes slide the upper lid down over the eyeball (blink) rather than pop. The eye
openings and the lip seam are recessed behind the eyeball / mouth-cavity geoms, so the eyes show
through and a dark mouth line shows between the lips; opening the jaw exposes the dark cavity.
Every shape and size here is an artistic assumption, not a measurement.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

# ----------------------------------------------------------------------------------------------
# Dimensions (metres, head frame). All artistic assumptions for an average adult.
EYE_Y = 0.0315          # half the interpupillary distance
EYE_R = 0.0120          # eyeball radius
LID_R = 0.0134          # eyelid skin sphere, concentric with the eyeball
IN_R = 0.0092           # the open eye's recess sits inside the eyeball: hidden behind it
Y_IN, Y_OUT = 0.0188, 0.0448  # inner / outer canthus |y|
Z_MOUTH = -0.0685       # lip seam height
MOUTH_HALF = 0.0250     # half the mouth width
X_AXIS = 0.045          # the vertical ray axis (behind the eyes)
X_CAP = 0.068           # crown cap centre
Z_CAP = 0.035           # above this the rays tilt up into the cap
H_CAP = 0.10            # height-parameter span of the cap (0 -> 90 degrees)
Z_LOW = Z_MOUTH - 8 * 0.0014  # below this the rays tilt down under the jaw
H_LOW = 0.095
GAMMA_LOW = np.radians(68)
NECK_AXIS_X = 0.052
NECK_R = 0.0435         # neck radius under the head (it widens by 6 mm towards the shoulders)
HEAD_PIVOT = (0.045, 0.0, -0.085)  # head/neck joint, relative to the eye midpoint
CAVITY = dict(pos=(-0.011, 0.0, -0.074), size=(0.021, 0.027, 0.019))
TEETH = dict(pos=(-0.0285, 0.0, -0.0722), size=(0.0045, 0.0175, 0.0035))
N_COLS = 88
FACE_SHIFT = 0.003      # the face sits this much behind the eyes' nominal depth
CAVITY["pos"] = (CAVITY["pos"][0] + FACE_SHIFT, *CAVITY["pos"][1:])
TEETH["pos"] = (TEETH["pos"][0] + FACE_SHIFT, *TEETH["pos"][1:])

# The shape list lives once, in twin.face (which reads what this script writes).
from twin.face import BLENDSHAPES as NAMES  # noqa: E402

# ----------------------------------------------------------------------------------------------
# Signed-distance primitives (vectorised over (..., 3) arrays)


def ring_faces(n_rows: int, n_cols: int) -> list[tuple[int, int, int]]:
    """Two triangles per cell of a grid of ``n_rows`` rings of ``n_cols`` vertices, closed around."""
    F = []
    for r in range(n_rows - 1):
        for c in range(n_cols):
            c1 = (c + 1) % n_cols
            a, b, cc, dd = r * n_cols + c, r * n_cols + c1, (r + 1) * n_cols + c, (r + 1) * n_cols + c1
            F += [(a, b, dd), (a, dd, cc)]
    return F

def _ellipsoid(p, c, r):
    q = (p - np.asarray(c)) / np.asarray(r)
    k0 = np.linalg.norm(q, axis=-1)
    k1 = np.linalg.norm(q / np.asarray(r), axis=-1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-9)


def _sphere(p, c, r):
    return np.linalg.norm(p - np.asarray(c), axis=-1) - r


def _capsule(p, a, b, ra, rb):
    a, b = np.asarray(a), np.asarray(b)
    ab = b - a
    h = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    d = np.linalg.norm(p - (a + h[..., None] * ab), axis=-1)
    return d - (ra + (rb - ra) * h)


def _smin(a, b, k):
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def _smax(a, b, k):
    return -_smin(-a, -b, k)


def head_sdf(p):
    """Signed distance (approximate away from the surface) of the bare head."""
    p = p - np.array([FACE_SHIFT, 0.0, 0.0])
    d = _ellipsoid(p, (0.068, 0, 0.026), (0.098, 0.076, 0.100))                 # cranium
    d = _smin(d, _ellipsoid(p, (0.030, 0, -0.034), (0.064, 0.066, 0.066)), 0.02)  # mid-face
    d = _smin(d, _ellipsoid(p, (0.034, 0, -0.076), (0.064, 0.053, 0.038)), 0.02)  # mandible
    d = _smin(d, _ellipsoid(p, (-0.019, 0, -0.098), (0.016, 0.020, 0.017)), 0.012)  # chin
    d = _smin(d, _capsule(p, (NECK_AXIS_X, 0, -0.07), (NECK_AXIS_X + 0.01, 0, -0.30), NECK_R,
                          NECK_R + 0.006), 0.016)                                   # neck
    for s in (-1, 1):
        d = _smin(d, _ellipsoid(p, (-0.006, s * 0.040, -0.019), (0.018, 0.021, 0.015)), 0.016)
        d = _smin(d, _ellipsoid(p, (-0.013, s * 0.029, 0.0165), (0.013, 0.024, 0.0095)), 0.012)
    # (the eye sockets and lids are applied along the rays in ``surface``: see eye_socket)
    # nose: bridge, tip, alae
    nose = _capsule(p, (-0.0185, 0, -0.002), (-0.0395, 0, -0.0355), 0.0058, 0.0080)
    nose = _smin(nose, _sphere(p, (-0.0400, 0, -0.0385), 0.0090), 0.006)
    for s in (-1, 1):
        nose = _smin(nose, _sphere(p, (-0.0270, s * 0.0135, -0.0425), 0.0074), 0.005)
    d = _smin(d, nose, 0.007)
    # lips
    lips = _ellipsoid(p, (-0.0325, 0, -0.0630), (0.0100, 0.0245, 0.0068))
    lips = _smin(lips, _ellipsoid(p, (-0.0305, 0, -0.0755), (0.0100, 0.0225, 0.0072)), 0.003)
    d = _smin(d, lips, 0.005)
    # ear roots (the ears themselves are separate shells: see ear_mesh)
    for s in (-1, 1):
        d = _smin(d, _ellipsoid(p, (0.066, s * 0.066, -0.016), (0.009, 0.008, 0.017)), 0.006)
    return d


# ----------------------------------------------------------------------------------------------
# Rays and surface search

def rays(alpha, h):
    """Origins and directions for azimuth alpha (0 = forward, -x) and height parameter h.

    Horizontal rays from the vertical axis between Z_LOW and Z_CAP; above, they tilt up to the
    crown; below, they tilt down (up to GAMMA_LOW) so they sweep under the jaw onto the neck."""
    alpha, h = np.broadcast_arrays(np.asarray(alpha, float), np.asarray(h, float))
    beta = np.clip((h - Z_CAP) / H_CAP, 0.0, 1.0) * (np.pi / 2)
    beta = beta - np.clip((Z_LOW - h) / H_LOW, 0.0, 1.0) * GAMMA_LOW
    zo = np.clip(h, Z_LOW, Z_CAP)
    xo = X_AXIS + (X_CAP - X_AXIS) * np.sin(np.maximum(beta, 0))
    o = np.stack([xo, np.zeros_like(xo), zo], -1)
    cb = np.cos(beta)
    d = np.stack([-cb * np.cos(alpha), cb * np.sin(alpha), np.sin(beta)], -1)
    return o, d


def march(o, d, sdf=head_sdf, t_max=0.20, steps=260, iters=22):
    """Largest t with sdf(o + t d) = 0, scanning inwards from t_max (the outermost surface)."""
    ts = np.linspace(t_max, 0.0, steps)
    n = len(o)
    first = np.full(n, -1)
    chunk = 2000
    for i0 in range(0, n, chunk):
        oo, dd = o[i0:i0 + chunk], d[i0:i0 + chunk]
        pts = oo[:, None, :] + ts[None, :, None] * dd[:, None, :]
        inside = sdf(pts) < 0
        has = inside.any(1)
        idx = np.argmax(inside, 1)
        idx[~has] = -1
        first[i0:i0 + chunk] = idx
    if (first <= 0).any():
        raise RuntimeError("a ray missed the head surface")
    lo, hi = ts[first], ts[first - 1]  # inside at lo, outside at hi
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        ins = sdf(o + mid[:, None] * d) < 0
        lo = np.where(ins, mid, lo)
        hi = np.where(ins, hi, mid)
    return 0.5 * (lo + hi)


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _bump2(y, z, cy, cz, ry, rz):
    """Compact smooth bump in the (y, z) plane: 1 at the centre, 0 outside the ellipse."""
    q = ((y - cy) / ry) ** 2 + ((z - cz) / rz) ** 2
    return np.where(q < 1, (1 - q) ** 2, 0.0)


# ----------------------------------------------------------------------------------------------
# Grid

def _column_angles(n):
    s = (np.arange(n) + 0.5) / n * 2 - 1          # -1..1, 0 = front
    a = 0.36
    return np.pi * s * (a + (1 - a) * s * s)


def _row_heights():
    def seg(z0, z1, dz):
        k = max(1, int(round((z1 - z0) / dz)))
        return list(np.linspace(z0, z1, k + 1)[:-1])

    z = []
    z += seg(Z_LOW - H_LOW, Z_LOW, 0.0030)
    # mouth band: exact seam row
    z += list(Z_MOUTH + 0.0014 * np.arange(-8, 0))
    z += list(Z_MOUTH + 0.0014 * np.arange(0, 12))
    z0 = z[-1] + 0.0022
    z += seg(z0, -0.0125, 0.0027)
    z += list(np.linspace(-0.0125, 0.0125, 21))      # eye band, 1.25 mm
    z += seg(0.0125 + 0.0024, Z_CAP, 0.0024)
    zc = list(Z_CAP + H_CAP * np.linspace(0, 1, 17)[:-1])  # cap up to (not incl.) the pole
    return np.array(z + zc)


class Grid:
    def __init__(self):
        self.alpha = _column_angles(N_COLS)
        self.h = _row_heights()
        self.nr, self.nc = len(self.h), N_COLS
        h = self.h
        self.j_m = int(np.argmin(abs(h - Z_MOUTH)))
        self.j_lb = int(np.argmin(abs(h + 0.0110)))
        self.j_l = int(np.argmin(abs(h + 0.0050)))
        self.j_u = int(np.argmin(abs(h - 0.0050)))
        self.j_cr = int(np.argmin(abs(h - 0.0112)))
        self.j_eye0 = int(np.argmin(abs(h)))
        A, H = np.meshgrid(self.alpha, self.h)
        self.A, self.H = A.ravel(), H.ravel()
        self.row = np.repeat(np.arange(self.nr), self.nc)
        self.col = np.tile(np.arange(self.nc), self.nr)
        # y of each column at eye level (for the eye parameterisation)
        o, d = rays(self.alpha, np.zeros(self.nc))
        t = march(o, d)
        self.y_col = (o + t[:, None] * d)[:, 1]

    def faces(self):
        nr, nc = self.nr, self.nc
        f, ft = [], []
        vt_id = lambda r, c: r * (nc + 1) + c  # noqa: E731
        for r in range(nr - 1):
            for c in range(nc):
                c1 = (c + 1) % nc
                a, b, cc, dd = r * nc + c, r * nc + c1, (r + 1) * nc + c, (r + 1) * nc + c1
                ta, tb, tc, td = vt_id(r, c), vt_id(r, c + 1), vt_id(r + 1, c), vt_id(r + 1, c + 1)
                f += [(a, b, dd), (a, dd, cc)]
                ft += [(ta, tb, td), (ta, td, tc)]
        pole = nr * nc
        tpole = nr * (nc + 1)
        r = nr - 1
        for c in range(nc):
            c1 = (c + 1) % nc
            f.append((r * nc + c, r * nc + c1, pole))
            ft.append((vt_id(r, c), vt_id(r, c + 1), tpole))
        return np.array(f), np.array(ft)

    def texcoords(self):
        # texel centres: vertex (r, c) sits at the centre of texture cell (c, r) (see face_texture)
        u = (np.arange(self.nc + 1) + 0.5) / (self.nc + 1)
        v = (np.arange(self.nr) + 0.5) / self.nr
        U, V = np.meshgrid(u, v)
        return np.concatenate([np.stack([U.ravel(), V.ravel()], -1), [[0.5, 1.0]]])


# ----------------------------------------------------------------------------------------------
# Eyes: margin curves and lid states

def _eye_s(y_abs):
    return (y_abs - Y_IN) / (Y_OUT - Y_IN)


def _margins(s):
    sc = np.clip(s, 0, 1)
    can = -0.0010 + 0.0022 * sc
    up = can + 0.0066 * np.sin(np.pi * sc ** 0.85) ** 0.9
    lo = can - 0.0043 * np.sin(np.pi * sc ** 1.15) ** 1.1
    return can, up, lo


def _lid_profile(s):
    return np.where((s > 0) & (s < 1), np.sin(np.pi * np.clip(s, 0, 1)), 0.0)


EYE_STATES = {
    "open": dict(up=0.0, lo=0.0, close=0.0, deep=1.0),
    "blink": dict(up=0.0, lo=0.0008, close=1.0, deep=0.0),
    "squint": dict(up=-0.0013, lo=0.0018, close=0.0, deep=1.0),
    "wide": dict(up=0.0024, lo=-0.0005, close=0.0, deep=1.0),
    "cheek": dict(up=0.0, lo=0.0014, close=0.0, deep=1.0),
}


def eye_heights(grid, state_left="open", state_right="open"):
    """Warped height parameter per vertex and the 'deep' factor (open-eye recess) per vertex."""
    g = grid
    H = g.H.copy()
    deep = np.zeros_like(H)
    closed = np.zeros_like(H)
    hl, hu = g.h[g.j_l], g.h[g.j_u]
    hlb, hcr = g.h[g.j_lb], g.h[g.j_cr]
    for side, state in ((-1, state_left), (1, state_right)):
        st = EYE_STATES[state]
        yabs = side * g.y_col
        s = _eye_s(yabs)
        width = Y_OUT - Y_IN
        can, zu, zl = _margins(s)
        prof = _lid_profile(s)
        zl = zl + st["lo"] * prof
        zu = zu + st["up"] * prof
        zu = zu - st["close"] * (zu - zl) * 0.85
        zu = np.maximum(zu, zl + 2e-4)
        # outside the eye, return to the identity rows within 6 mm
        dist = np.where(s < 0, -s, np.where(s > 1, s - 1, 0.0)) * width
        b = _smoothstep(dist / 0.006)
        Zu = np.where((s > 0) & (s < 1), zu, can + (hu - can) * b)
        Zl = np.where((s > 0) & (s < 1), zl, can + (hl - can) * b)
        Zu = np.maximum(Zu, Zl + 4e-4)  # rows never coincide (keeps vertices distinct)
        ok = (yabs > Y_IN - 0.0065) & (yabs < Y_OUT + 0.0065) & (side * g.y_col > 0)
        cols = np.nonzero(ok)[0]
        for c in cols:
            sel = (g.col == c) & (g.row >= g.j_lb) & (g.row <= g.j_cr)
            r = g.row[sel]
            H[sel] = np.interp(r, [g.j_lb, g.j_l, g.j_u, g.j_cr], [hlb, Zl[c], Zu[c], hcr])
            interior = (r > g.j_l) & (r < g.j_u)
            gap = Zu[c] - Zl[c]
            if 0 < s[c] < 1:
                f = _smoothstep(gap / 0.0012)
                deep[np.nonzero(sel)[0][interior]] = st["deep"] * f
                closed[np.nonzero(sel)[0][interior]] = st["close"] * prof[c]
    return H, deep, closed


def eye_socket(o, d, t):
    """Carve the orbits into the bare head along the rays and lay the lid spheres in them.

    Done on the ray parameter (a height field along each ray), so the result can never
    overhang the rays: a smooth max of the carved surface and the lid sphere."""
    p = o + t[:, None] * d
    y, z = p[:, 1], p[:, 2]
    for s in (-1, 1):
        dy = s * y - 0.0295
        ry = np.where(dy < 0, 0.019, 0.024)
        q = (dy / ry) ** 2 + ((z - 0.0005) / 0.0175) ** 2
        t = t - 0.0150 * np.where(q < 1, (1 - q) ** 2, 0.0)
    for s in (-1, 1):
        oc = o - np.array([0.0, s * EYE_Y, 0.0])
        b = np.einsum("ij,ij->i", d, oc)
        disc = b * b - (np.einsum("ij,ij->i", oc, oc) - LID_R ** 2)
        t_lid = np.where(disc > 0, -b + np.sqrt(np.maximum(disc, 0)), -1.0)
        t = _smax(t, t_lid, 0.0025)
    return t


def surface(grid, H, deep, closed, idx=None):
    """Vertex positions for the warped heights, with the eye recess / closed-lid groove."""
    g = grid
    idx = np.arange(len(H)) if idx is None else idx
    o, d = rays(g.A[idx], H[idx])
    t = eye_socket(o, d, march(o, d))
    dp, cl = deep[idx], closed[idx]
    for side in (-1, 1):
        c = np.array([0.0, side * EYE_Y, 0.0])
        m = (dp > 0) & (np.sign(g.y_col[g.col[idx]]) == side)
        if m.any():
            oc = o[m] - c
            bb = np.einsum("ij,ij->i", d[m], oc)
            cc = np.einsum("ij,ij->i", oc, oc) - IN_R ** 2
            disc = bb * bb - cc
            t_in = np.where(disc > 0, -bb + np.sqrt(np.maximum(disc, 0)), -bb)
            t_in = np.maximum(t_in, t[m] - 0.008)  # never deeper than 8 mm
            t[m] = t[m] + (np.minimum(t_in, t[m]) - t[m]) * dp[m]
    t = t - 0.00045 * cl  # closed-lid crease
    return o + t[:, None] * d


def mouth_seam(grid, P):
    """Push the seam row (and a little of its neighbours) back behind the mouth-cavity front."""
    g = grid
    y = P[:, 1]
    taper = 1 - _smoothstep((np.abs(y) - (MOUTH_HALF - 0.0045)) / 0.0045)
    depth = np.zeros(len(P))
    depth[g.row == g.j_m] = 0.022
    depth[(g.row == g.j_m - 1) | (g.row == g.j_m + 1)] = 0.0012
    depth *= taper
    front = np.cos(g.A) > 0.5
    depth *= front
    _, d = rays(g.A, g.H)
    return P - depth[:, None] * d


# ----------------------------------------------------------------------------------------------
# Ears: closed shells (part of the head mesh, no blendshape moves them), rooted in the head's side

EAR_TILT = 0.26         # the ear's long axis leans back from vertical (rad)
EAR_FLARE = 0.42        # the ear stands out from the side of the head by this angle (rad)
EAR_HALF = (0.0165, 0.0300, 0.0030)  # half width (front-back), half height, half thickness
EAR_ROOT_Z = -0.011     # height of the ear's front edge (tragus) relative to the eye midpoint
EAR_ROOT_ALPHA = 1.86   # azimuth of the front edge (0 = forward)


def ear_mesh(side, n_theta=24):
    """One ear (side -1 = the patient's left, y < 0): a lens-shaped shell, its outer face relieved
    with a helix rim, an antihelix ridge, a concha bowl and a fleshy lobe; the front edge sits in
    the skin of the head and the back edge stands out from it (EAR_FLARE)."""
    o, d = rays(np.array([EAR_ROOT_ALPHA]), np.array([EAR_ROOT_Z]))
    root = (o + march(o, d)[:, None] * d)[0]
    root[1] = abs(root[1]) - 0.0015
    ev = np.array([np.sin(EAR_TILT), 0.0, np.cos(EAR_TILT)])
    eu0 = np.array([np.cos(EAR_TILT), 0.0, -np.sin(EAR_TILT)])
    eu = np.cos(EAR_FLARE) * eu0 + np.sin(EAR_FLARE) * np.array([0.0, 1.0, 0.0])
    en = np.cross(ev, eu)
    en = en if en[1] > 0 else -en
    au, av, an = EAR_HALF
    centre = root + au * eu + 0.6 * an * en
    th = np.linspace(-np.pi, np.pi, n_theta, endpoint=False) + np.pi / n_theta
    # rings: outer face (rho from the centre to the rim), rim, inner face back towards its pole
    rho_out = np.array([0.18, 0.36, 0.52, 0.66, 0.78, 0.88, 0.95])
    rho_in = np.array([0.88, 0.55])
    rho = np.concatenate([rho_out, [1.0], rho_in])
    z_side = np.concatenate([np.sqrt(1 - rho_out ** 4), [0.0], -np.sqrt(1 - rho_in ** 4)])
    R, T = np.meshgrid(rho, th, indexing="ij")
    Z = np.repeat(z_side[:, None], n_theta, 1)
    cu, sv = np.cos(T), np.sin(T)
    narrow = 1 - 0.28 * np.maximum(-sv, 0) ** 2          # the lobe is narrower than the top
    U, Vv = R * cu * narrow, R * sv
    outer = np.repeat((z_side > 0)[:, None], n_theta, 1)

    def band(t, lo, hi, soft):
        return _smoothstep((t - lo) / soft) * _smoothstep((hi - t) / soft)

    def relief(R, T, U, Vv):
        helix = 0.0030 * np.exp(-((R - 0.90) / 0.09) ** 2) * band(T, -1.2, 2.7, 0.45)
        anti = 0.0016 * np.exp(-((R - 0.60) / 0.11) ** 2) * band(T, -0.7, 1.9, 0.45)
        concha = -0.0055 * np.clip(1 - ((U + 0.22) / 0.50) ** 2 - ((Vv + 0.12) / 0.42) ** 2, 0, 1) ** 1.5
        lobe = 0.0018 * np.clip(1 - ((U + 0.05) / 0.55) ** 2 - ((Vv + 0.80) / 0.30) ** 2, 0, 1)
        return helix + anti + concha + lobe

    rel = np.where(outer, relief(R, T, U, Vv), 0.0)
    P = (centre + (au * U)[..., None] * eu + (av * Vv)[..., None] * ev + (an * Z + rel)[..., None] * en)
    P = P.reshape(-1, 3)
    z0 = np.zeros(1)
    poles = np.stack([centre + (an + relief(z0, z0, z0, z0)[0]) * en, centre - an * en])
    V = np.concatenate([P, poles])
    nr, nt = len(rho), n_theta
    F = ring_faces(nr, nt)
    p0, p1 = nr * nt, nr * nt + 1
    F += [(p0, (c + 1) % nt, c) for c in range(nt)]
    F += [(p1, (nr - 1) * nt + c, (nr - 1) * nt + (c + 1) % nt) for c in range(nt)]
    F = np.array(F)
    # outward orientation: positive signed volume
    vol = np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum()
    if vol < 0:
        F = F[:, ::-1].copy()
    if side < 0:
        V = V * np.array([1.0, -1.0, 1.0])
        F = F[:, ::-1].copy()
    return V, F


# ----------------------------------------------------------------------------------------------
# Build the face

def build_face(grid, state_left="open", state_right="open", base=None):
    H, deep, closed = eye_heights(grid, state_left, state_right)
    if base is None:
        P = surface(grid, H, deep, closed)
    else:  # only the eye band changes between lid states
        P = base.copy()
        band = (grid.row >= grid.j_lb) & (grid.row <= grid.j_cr) & (
            np.abs(grid.y_col[grid.col]) > Y_IN - 0.007) & (np.abs(grid.y_col[grid.col]) < Y_OUT + 0.007)
        idx = np.nonzero(band)[0]
        P[idx] = surface(grid, H, deep, closed, idx)
    return P


def blendshapes(grid, V0, lid):
    """Vertex deltas per ARKit name. ``lid`` maps (side, state) -> positions."""
    g = grid
    x, y, z = V0[:, 0], V0[:, 1], V0[:, 2]
    front = (x < 0.035).astype(float) * (np.cos(g.A) > 0.3)
    upper = np.where(g.row > g.j_m, 1.0, np.where(g.row == g.j_m, 0.5, 0.0))
    lower = 1.0 - upper
    D = {}

    def vec(w, dx, dy, dz):
        w = w * front
        return np.stack([w * dx, w * dy, w * dz], -1)

    above_lid = _smoothstep((z - 0.0065) / 0.006)   # brow shapes leave the lid margins alone
    below_lid = 1 - _smoothstep((z + 0.0135) / 0.005)
    for name, sgn in (("Left", -1), ("Right", 1)):
        # brows
        w = _bump2(y, z, sgn * 0.025, 0.019, 0.026, 0.017) * above_lid
        wg = _bump2(y, z, sgn * 0.008, 0.013, 0.011, 0.012)
        D[f"browDown{name}"] = vec(w, -0.0012, -sgn * 0.0022, -0.0042) + vec(wg, -0.0016, -sgn * 0.0008, -0.001)
        w = _bump2(y, z, sgn * 0.041, 0.022, 0.022, 0.022) * above_lid
        D[f"browOuterUp{name}"] = vec(w, 0.0, 0.0, 0.0055)
        # cheeks (the lower lid part comes from the lid state)
        w = _bump2(y, z, sgn * 0.037, -0.024, 0.024, 0.020) * below_lid
        D[f"cheekSquint{name}"] = vec(w, -0.0022, 0.0, 0.0032) + lid[(sgn, "cheek")] - V0
        D[f"eyeBlink{name}"] = lid[(sgn, "blink")] - V0
        D[f"eyeSquint{name}"] = lid[(sgn, "squint")] - V0
        D[f"eyeWide{name}"] = lid[(sgn, "wide")] - V0
        # nose
        w = _bump2(y, z, sgn * 0.011, -0.030, 0.012, 0.020)
        D[f"noseSneer{name}"] = vec(w, -0.0008, 0.0, 0.0030)
        # mouth corners
        w = _bump2(y, z, sgn * 0.027, -0.066, 0.026, 0.030)
        wc = _bump2(y, z, sgn * 0.037, -0.040, 0.020, 0.022)
        D[f"mouthSmile{name}"] = vec(w, 0.0038, sgn * 0.0048, 0.0062) + vec(wc, -0.0025, 0.0, 0.0022)
        w = _bump2(y, z, sgn * 0.027, -0.071, 0.022, 0.026)
        D[f"mouthFrown{name}"] = vec(w, -0.0008, sgn * 0.0008, -0.0052)
        w = _bump2(y, z, sgn * 0.026, -0.0685, 0.016, 0.018)
        D[f"mouthDimple{name}"] = vec(w, 0.0030, -sgn * 0.0012, 0.0005)
        w = _bump2(y, z, sgn * 0.026, -0.070, 0.022, 0.022)
        D[f"mouthStretch{name}"] = vec(w, 0.0012, sgn * 0.0058, -0.0022)
        w = _bump2(y, z, sgn * 0.011, -0.062, 0.020, 0.014) * upper
        D[f"mouthUpperUp{name}"] = vec(w, -0.0010, 0.0, 0.0042)
        w = _bump2(y, z, sgn * 0.011, -0.078, 0.020, 0.016) * lower
        D[f"mouthLowerDown{name}"] = vec(w, -0.0010, 0.0, -0.0045)
    w = _bump2(y, z, 0.0, 0.0235, 0.034, 0.019) * above_lid * np.exp(-((np.abs(y) - 0.012) / 0.016) ** 2)
    D["browInnerUp"] = vec(w, -0.0004, 0.0, 0.0062)
    # jaw: rotate the lower face about the jaw hinge
    ay = np.abs(y)
    spread = 0.0010 + 0.026 * _smoothstep((ay - 0.021) / 0.026)
    centre = Z_MOUTH - 0.35 * (spread - 0.001)
    wv = np.clip(0.5 + (centre - z) / (2 * spread), 0, 1)
    wv = np.where(ay < 0.021, lower, wv)
    wb = 1 - _smoothstep((x - 0.015) / 0.07)
    wn = _smoothstep((z + 0.19) / 0.06)
    wj = wv * wb * wn * (np.cos(g.A) > -0.2)
    ang = -0.20
    px, pz = 0.072, -0.032
    rx = (x - px) * np.cos(ang) + (z - pz) * np.sin(ang) + px
    rz = -(x - px) * np.sin(ang) + (z - pz) * np.cos(ang) + pz
    jaw = np.stack([wj * (rx - x), np.zeros_like(x), wj * (rz - z)], -1)
    D["jawOpen"] = jaw
    lipmask = _bump2(y, z, 0.0, -0.072, 0.034, 0.016)
    D["mouthClose"] = -jaw * (lipmask * lower)[:, None] + vec(lipmask * upper, 0, 0, -0.001)
    lm = _bump2(y, z, 0.0, -0.069, 0.033, 0.017)
    cm = np.clip(1 - (y / 0.021) ** 2, 0, 1)
    D["mouthFunnel"] = vec(lm, -0.0058, 0, 0) + np.stack(
        [0 * y, -0.22 * y * lm, lm * cm * (0.0026 * upper - 0.0032 * lower)], -1) * front[:, None]
    D["mouthPucker"] = vec(lm, -0.0068, 0, 0) + np.stack(
        [0 * y, -0.34 * y * lm, lm * (0.0006 * lower - 0.0006 * upper)], -1) * front[:, None]
    w = _bump2(y, z, 0.0, -0.0765, 0.026, 0.0085) * lower
    D["mouthRollLower"] = vec(w, 0.0042, 0.0, 0.0016)
    w = _bump2(y, z, 0.0, -0.0615, 0.026, 0.0085) * upper
    D["mouthRollUpper"] = vec(w, 0.0040, 0.0, -0.0014)
    w = _bump2(y, z, 0.0, -0.095, 0.030, 0.034) * lower
    D["mouthShrugLower"] = vec(w, -0.0022, 0.0, 0.0040)
    w = _bump2(y, z, 0.0, -0.060, 0.030, 0.016) * upper
    D["mouthShrugUpper"] = vec(w, -0.0018, 0.0, 0.0022)
    assert set(D) == set(NAMES), set(NAMES) ^ set(D)
    return {k: D[k] for k in NAMES}


# ----------------------------------------------------------------------------------------------
# Texture (grid-parameter space)

def face_texture(grid, V0, scale=4):
    g = grid
    W, Hh = (g.nc + 1) * scale, g.nr * scale
    # texel -> fractional (row, col)
    u = (np.arange(W) + 0.5) / scale - 0.5
    v = (np.arange(Hh) + 0.5) / scale - 0.5
    U, Vv = np.meshgrid(np.clip(u, 0, g.nc), np.clip(v, 0, g.nr - 1))
    grid_v = V0[: g.nr * g.nc].reshape(g.nr, g.nc, 3)
    grid_v = np.concatenate([grid_v, grid_v[:, :1]], 1)     # seam column
    c0 = np.floor(U).astype(int).clip(0, g.nc - 1)
    r0 = np.floor(Vv).astype(int).clip(0, g.nr - 2)
    fu, fv = U - c0, Vv - r0
    P = ((1 - fu)[..., None] * (1 - fv)[..., None] * grid_v[r0, c0] + fu[..., None] * (1 - fv)[..., None]
         * grid_v[r0, c0 + 1] + (1 - fu)[..., None] * fv[..., None] * grid_v[r0 + 1, c0]
         + fu[..., None] * fv[..., None] * grid_v[r0 + 1, c0 + 1])
    x, y, z = P[..., 0], P[..., 1], P[..., 2]
    row = Vv
    front = x < 0.02
    col = np.ones(P.shape[:2] + (3,))

    def paint(mask, rgb):
        mask = np.clip(mask, 0, 1)[..., None]
        col[:] = col * (1 - mask) + np.asarray(rgb) * mask

    ay = np.abs(y)
    # cheeks, faint warmth on the cheekbones (kept clear of the nose and mouth)
    paint(0.16 * _bump2(ay, z, 0.047, -0.014, 0.017, 0.013) * front, (0.98, 0.90, 0.88))
    # lips
    t = np.clip(ay / 0.0255, 0, 1)
    bow = 0.0011 * np.exp(-((ay - 0.0055) / 0.0035) ** 2) - 0.0007 * np.exp(-(ay / 0.0025) ** 2)
    z_up = Z_MOUTH + (0.0072 + bow) * np.sqrt(np.clip(1 - t ** 2.2, 0, 1))
    z_lo = Z_MOUTH - 0.0088 * np.sqrt(np.clip(1 - t ** 2, 0, 1))
    soft = 0.0007
    m = _smoothstep((z_up - z) / soft + 0.5) * _smoothstep((z - z_lo) / soft + 0.5) * front
    m *= 1 - _smoothstep((ay - 0.0245) / 0.002)
    paint(0.75 * m, (0.84, 0.62, 0.60))
    # brows: an arch, thick inside, thin outside, soft edges
    sb = np.clip((ay - 0.008) / 0.046, 0, 1)
    zb = 0.0158 + 0.0050 * np.sin(np.pi * np.clip(sb * 1.1, 0, 1)) ** 0.8 - 0.002 * sb
    th = 0.0030 * (1 - 0.55 * sb)
    mb = np.clip(1 - ((z - zb) / th) ** 2, 0, 1) ** 0.6
    mb *= _smoothstep((ay - 0.0085) / 0.004) * (1 - _smoothstep((ay - 0.052) / 0.005)) * front
    paint(0.92 * mb, (0.20, 0.15, 0.12))
    # lash lines (rows of the lid grid) and the inner lids
    eye = (ay > Y_IN - 0.001) & (ay < Y_OUT + 0.001) & front & (z > -0.015) & (z < 0.015)
    up_l = np.exp(-((row - (g.j_u - 0.35)) / 0.55) ** 2)
    lo_l = np.exp(-((row - (g.j_l + 0.3)) / 0.5) ** 2)
    inner = (row > g.j_l + 0.5) & (row < g.j_u - 0.5)
    sx = _eye_s(ay)
    fade = _smoothstep(sx / 0.12) * _smoothstep((1 - sx) / 0.12)
    paint(0.55 * lo_l * eye * fade, (0.55, 0.42, 0.40))
    paint(0.5 * inner * eye * fade, (0.93, 0.80, 0.78))
    paint(0.92 * up_l * eye * _smoothstep((sx + 0.05) / 0.15) * _smoothstep((1.08 - sx) / 0.15),
          (0.10, 0.08, 0.08))
    # upper-lid crease shading
    paint(0.25 * np.exp(-((z - 0.0105 - 0.002 * np.sin(np.pi * np.clip(sx, 0, 1))) / 0.0012) ** 2) * eye * fade,
          (0.80, 0.70, 0.68))
    # nostrils
    for s in (-1, 1):
        paint(0.7 * _bump2(y, z, s * 0.0080, -0.0478, 0.0036, 0.0022) * (x < -0.02), (0.36, 0.29, 0.28))
    img = (np.clip(col, 0, 1) * 255 + 0.5).astype(np.uint8)
    return img[::-1]  # first image row = top of the texture (v = 1)


def write_png(path, img):
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[r].tobytes() for r in range(h))

    def chunk(tag, data):
        c = struct.pack(">I", len(data)) + tag + data
        return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    Path(path).write_bytes(png)


# ----------------------------------------------------------------------------------------------
# Hair

HAIRLINE = (  # (|azimuth| rad, height of the hairline m): forehead, temple, sideburn, over the ear, nape
    (0.0, 0.060), (0.45, 0.057), (0.85, 0.046), (1.15, 0.028), (1.38, 0.006), (1.52, -0.006),
    (1.64, 0.012), (1.78, 0.031), (2.02, 0.036), (2.25, 0.024), (2.45, -0.010), (2.75, -0.042),
    (np.pi, -0.052))


def hair_mesh(n_cols=96, n_rows=16):
    """Short hair: the scalp offset along the rays above a hairline that runs over the temples,
    down into short sideburns, up and around the ears and down to the nape; thickest over the
    crown and front (1.5 cm), thin at the sides (5 mm), feathered to nothing at the hairline."""
    alpha = np.linspace(-np.pi, np.pi, n_cols, endpoint=False)
    ka, kh = np.array(HAIRLINE).T
    h_line = np.interp(np.abs(alpha), ka, kh)
    k = np.exp(-0.5 * (np.arange(-3, 4) / 1.2) ** 2)
    h_line = np.convolve(np.concatenate([h_line[-3:], h_line, h_line[:3]]), k / k.sum(), "valid")
    h_line += 0.0018 * np.sin(5 * alpha + 0.7) + 0.0012 * np.sin(11 * alpha + 2.1)  # an uneven edge
    h_top = Z_CAP + H_CAP
    s = np.linspace(0, 1, n_rows + 1)[:-1]
    S, A = np.meshgrid(s, alpha, indexing="ij")
    Hh = h_line[None, :] + (h_top - h_line[None, :]) * (S ** 0.8)
    o, d = rays(A.ravel(), Hh.ravel())
    t = march(o, d)
    P0 = o + t[:, None] * d
    zt = P0[:, 2]
    side = np.abs(np.sin(A.ravel())) * (1 - _smoothstep((zt - 0.030) / 0.05))
    front = _smoothstep((np.cos(A.ravel()) - 0.2) / 0.6)
    thick = 0.0135 - 0.0080 * side + 0.0025 * front * _smoothstep((zt - 0.04) / 0.03)
    thick *= _smoothstep(S.ravel() / 0.22) ** 0.8
    thick = 0.0006 + thick * (1 + 0.05 * np.sin(7 * A.ravel() + 9 * S.ravel()))  # tufts
    P = P0 + thick[:, None] * d
    o1, d1 = rays(np.array([0.0]), np.array([h_top]))
    top = o1 + (march(o1, d1) + 0.0135)[:, None] * d1
    V = np.concatenate([P, top])
    F = ring_faces(n_rows, n_cols)
    pole = len(V) - 1
    r = n_rows - 1
    F += [(r * n_cols + c, r * n_cols + (c + 1) % n_cols, pole) for c in range(n_cols)]
    return V, _orient(V, np.array(F), np.array([X_CAP, 0, 0.02]))


def _orient(V, F, centre):
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    out = np.einsum("ij,ij->i", n, V[F].mean(1) - centre)
    return F if out.sum() > 0 else F[:, ::-1].copy()


def write_obj(path, V, F, T=None, FT=None, header=""):
    lines = [f"# {line}" for line in header.splitlines()]
    lines += [f"v {a:.5f} {b:.5f} {c:.5f}" for a, b, c in V]
    if T is not None:
        lines += [f"vt {a:.4f} {b:.4f}" for a, b in T]
        lines += [f"f {a + 1}/{ta + 1} {b + 1}/{tb + 1} {c + 1}/{tc + 1}"
                  for (a, b, c), (ta, tb, tc) in zip(F, FT)]
    else:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F]
    Path(path).write_text("\n".join(lines) + "\n")


# ----------------------------------------------------------------------------------------------
# MJCF

def _f(v):
    return " ".join(f"{x:.5g}" for x in v)


def patient_xml():
    eye_z = 1.17
    hip = np.array([0.05, 0.0, 0.42])            # torso pitch pivot (seat), patient frame
    pivot = np.array(HEAD_PIVOT) + [0, 0, eye_z]  # head pivot, patient frame
    neck_base = np.array([0.055, 0.0, 1.0])
    head_in_torso = pivot - hip
    face_in_head = -np.array(HEAD_PIVOT)
    neck_in_torso = neck_base - hip
    eye = lambda s: face_in_head + [0, s * EYE_Y, 0]  # noqa: E731
    three_q = np.array([-0.40, 0.30, 1.20])
    tgt = np.array([0.0, 0.0, 1.15])
    fwd = (tgt - three_q) / np.linalg.norm(tgt - three_q)
    right = np.cross(fwd, [0, 0, 1])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)

    def eye_body(side, s):
        return f"""
          <body name="patient_eye_{side}" pos="{_f(eye(s))}" gravcomp="1">
            <inertial pos="0 0 0" mass="0.0075" diaginertia="4.3e-7 4.3e-7 4.3e-7"/>
            <joint name="patient_eye_{side}_yaw" class="patient_eye" axis="0 0 1" range="-0.6 0.6"/>
            <joint name="patient_eye_{side}_pitch" class="patient_eye" axis="0 1 0" range="-0.45 0.45"/>
            <geom name="patient_eye_{side}_sclera" type="sphere" size="{EYE_R}" material="patient_sclera"/>
            <geom name="patient_eye_{side}_iris" type="ellipsoid" size="0.0014 0.0055 0.0055"
                  pos="-0.01105 0 0" material="patient_iris"/>
            <geom name="patient_eye_{side}_pupil" type="ellipsoid" size="0.0006 0.0023 0.0023"
                  pos="-0.01215 0 0" material="patient_pupil"/>
          </body>"""

    return f"""<mujoco model="patient">
  <!--
    Simulated screening-interview patient: a seated adult (head, eyes, neck, clothed torso) posed
    kinematically (qpos written each frame, gravity compensated), with an ARKit-blendshape face.
    GENERATED by models/patient/make_head.py: edit that script, not this file.

    Frame: the patient faces -x (towards a robot at the origin when placed at pos="1.1 0 0"),
    z up, +y to the patient's right. The midpoint between the eyes sits at (0, 0, {eye_z}) in the
    patient frame: seated eye height {eye_z} m. Joint signs: positive neck/eye yaw turns to the
    patient's left, positive pitch looks up, positive neck roll tilts the head towards the left
    shoulder, positive torso pitch slumps forward. Every shape and size is an artistic assumption.
    No lights: lighting belongs to the scene.
  -->
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast"/>

  <asset>
    <texture name="patient_face" type="2d" file="face.png"/>
    <material name="patient_skin" texture="patient_face" rgba="0.87 0.70 0.60 1" specular="0.12"
              shininess="0.25"/>
    <material name="patient_skin_plain" rgba="0.87 0.70 0.60 1" specular="0.12" shininess="0.25"/>
    <material name="patient_hair" rgba="0.24 0.16 0.10 1" specular="0.25" shininess="0.45"/>
    <material name="patient_sclera" rgba="0.93 0.92 0.89 1" specular="0.5" shininess="0.8"/>
    <material name="patient_iris" rgba="0.33 0.22 0.12 1" specular="0.6" shininess="0.9"/>
    <material name="patient_pupil" rgba="0.02 0.02 0.02 1" specular="0.7" shininess="0.9"/>
    <material name="patient_mouth" rgba="0.16 0.05 0.06 1" specular="0.05"/>
    <material name="patient_teeth" rgba="0.90 0.88 0.82 1" specular="0.3" shininess="0.6"/>
    <material name="patient_shirt" rgba="0.28 0.36 0.48 1" specular="0.05" shininess="0.1"/>
    <material name="patient_trousers" rgba="0.18 0.19 0.22 1" specular="0.05" shininess="0.1"/>
    <mesh name="patient_face" file="head.obj" inertia="shell"/>
    <mesh name="patient_hair" file="hair.obj" inertia="shell"/>
  </asset>

  <default>
    <default class="patient">
      <geom contype="0" conaffinity="0" group="2" density="0"/>
      <joint type="hinge" damping="2" armature="0.01" limited="true"/>
      <default class="patient_eye">
        <joint damping="0.01" armature="1e-4"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="patient" childclass="patient">
      <camera name="patient_front" pos="-0.45 0 {eye_z - 0.02:.3f}" xyaxes="0 -1 0 0 0 1" fovy="30"/>
      <camera name="patient_three_quarter" pos="{_f(three_q)}" xyaxes="{_f(right)} {_f(up)}" fovy="32"/>
      <geom name="patient_seat_pelvis" type="ellipsoid" size="0.12 0.17 0.09" pos="{_f(hip + [0.02, 0, 0])}"
            material="patient_trousers"/>
      <geom name="patient_thigh_left" type="capsule" size="0.075" fromto="{_f(hip + [0, -0.095, -0.02])} {_f(hip + [-0.40, -0.11, -0.02])}"
            material="patient_trousers"/>
      <geom name="patient_thigh_right" type="capsule" size="0.075" fromto="{_f(hip + [0, 0.095, -0.02])} {_f(hip + [-0.40, 0.11, -0.02])}"
            material="patient_trousers"/>
      <body name="patient_torso" pos="{_f(hip)}" gravcomp="1">
        <inertial pos="0 0 0.3" mass="30" diaginertia="1.2 1.0 0.5"/>
        <joint name="patient_torso_pitch" axis="0 -1 0" range="-0.15 0.45"/>
        <geom name="patient_abdomen" type="ellipsoid" size="0.115 0.155 0.18" pos="0.005 0 0.17"
              material="patient_shirt"/>
        <geom name="patient_chest" type="ellipsoid" size="0.11 0.17 0.20" pos="0.0 0 0.38"
              material="patient_shirt"/>
        <geom name="patient_shoulders" type="capsule" size="0.055" fromto="0.012 -0.165 0.515 0.012 0.165 0.515"
              material="patient_shirt"/>
        <geom name="patient_trapezius_left" type="capsule" size="0.045" fromto="0.032 -0.03 0.543 0.018 -0.14 0.52"
              material="patient_shirt"/>
        <geom name="patient_trapezius_right" type="capsule" size="0.045" fromto="0.032 0.03 0.543 0.018 0.14 0.52"
              material="patient_shirt"/>
        <geom name="patient_upper_arm_left" type="ellipsoid" size="0.05 0.046" fromto="0.024 -0.205 0.55 0.006 -0.212 0.185"
              material="patient_shirt"/>
        <geom name="patient_upper_arm_right" type="ellipsoid" size="0.05 0.046" fromto="0.024 0.205 0.55 0.006 0.212 0.185"
              material="patient_shirt"/>
        <geom name="patient_forearm_left" type="capsule" size="0.029" fromto="0.01 -0.2 0.21 -0.235 -0.145 0.085"
              material="patient_shirt"/>
        <geom name="patient_forearm_right" type="capsule" size="0.029" fromto="0.01 0.2 0.21 -0.235 0.145 0.085"
              material="patient_shirt"/>
        <geom name="patient_forearm_muscle_left" type="ellipsoid" size="0.041 0.038" fromto="0.04 -0.207 0.23 -0.17 -0.16 0.12"
              material="patient_shirt"/>
        <geom name="patient_forearm_muscle_right" type="ellipsoid" size="0.041 0.038" fromto="0.04 0.207 0.23 -0.17 0.16 0.12"
              material="patient_shirt"/>
        <geom name="patient_hand_left" type="ellipsoid" size="0.046 0.036 0.015" pos="-0.272 -0.132 0.074" euler="0 -0.15 0"
              material="patient_skin_plain"/>
        <geom name="patient_hand_right" type="ellipsoid" size="0.046 0.036 0.015" pos="-0.272 0.132 0.074" euler="0 -0.15 0"
              material="patient_skin_plain"/>
        <geom name="patient_fingers_left" type="ellipsoid" size="0.034 0.035 0.011" pos="-0.322 -0.128 0.056" euler="0 -0.6 0"
              material="patient_skin_plain"/>
        <geom name="patient_fingers_right" type="ellipsoid" size="0.034 0.035 0.011" pos="-0.322 0.128 0.056" euler="0 -0.6 0"
              material="patient_skin_plain"/>
        <geom name="patient_thumb_left" type="capsule" size="0.0105" fromto="-0.25 -0.1 0.08 -0.298 -0.09 0.07"
              material="patient_skin_plain"/>
        <geom name="patient_thumb_right" type="capsule" size="0.0105" fromto="-0.25 0.1 0.08 -0.298 0.09 0.07"
              material="patient_skin_plain"/>
        <geom name="patient_collar" type="cylinder" size="0.05 0.01" pos="{_f(neck_in_torso + [0.003, 0, 0.0])}"
              material="patient_shirt"/>
        <body name="patient_neck" pos="{_f(neck_in_torso)}" gravcomp="1">
          <inertial pos="0 0 0.04" mass="1.0" diaginertia="0.002 0.002 0.001"/>
          <geom name="patient_neck" type="capsule" size="0.039" fromto="0.002 0 -0.03 0.0 0 {head_in_torso[2] - neck_in_torso[2]:.4f}"
                material="patient_skin_plain"/>
          <body name="patient_head" pos="{_f(head_in_torso - neck_in_torso)}" gravcomp="1">
            <inertial pos="{_f(face_in_head + [0.05, 0, 0.02])}" mass="4.5" diaginertia="0.025 0.027 0.020"/>
            <joint name="patient_neck_yaw" axis="0 0 1" range="-1.2 1.2"/>
            <joint name="patient_neck_pitch" axis="0 1 0" range="-0.6 0.5"/>
            <joint name="patient_neck_roll" axis="1 0 0" range="-0.5 0.5"/>
            <geom name="patient_face" type="mesh" mesh="patient_face" pos="{_f(face_in_head)}"
                  material="patient_skin"/>
            <geom name="patient_hair" type="mesh" mesh="patient_hair" pos="{_f(face_in_head)}"
                  material="patient_hair"/>
            <geom name="patient_mouth_cavity" type="ellipsoid" size="{_f(CAVITY['size'])}"
                  pos="{_f(face_in_head + CAVITY['pos'])}" material="patient_mouth"/>
            <geom name="patient_teeth_upper" type="ellipsoid" size="{_f(TEETH['size'])}"
                  pos="{_f(face_in_head + TEETH['pos'])}" material="patient_teeth"/>
            <site name="patient_eye_mid" pos="{_f(face_in_head)}" size="0.003" group="4"/>{eye_body("left", -1)}{eye_body("right", 1)}
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


# ----------------------------------------------------------------------------------------------

def main():
    grid = Grid()
    V0 = build_face(grid)
    lid = {}
    for sgn in (-1, 1):
        for state in ("blink", "squint", "wide", "cheek"):
            args = (state, "open") if sgn < 0 else ("open", state)
            lid[(sgn, state)] = build_face(grid, *args, base=V0)
    o, d = rays(np.array([0.0]), np.array([Z_CAP + H_CAP]))
    pole = o + march(o, d)[:, None] * d
    V0 = mouth_seam(grid, V0)
    for k in lid:
        lid[k] = mouth_seam(grid, lid[k])
    D = blendshapes(grid, V0, lid)
    V0 = np.concatenate([V0, pole])
    F, FT = grid.faces()
    centre = np.array([0.05, 0, -0.03])
    n = np.cross(V0[F[:, 1]] - V0[F[:, 0]], V0[F[:, 2]] - V0[F[:, 0]])
    if np.einsum("ij,ij->i", n, V0[F].mean(1) - centre).sum() < 0:
        F, FT = F[:, ::-1].copy(), FT[:, ::-1].copy()
    T = grid.texcoords()
    n_grid = len(V0)
    for side in (-1, 1):  # the ears: plain skin (a white texel of the face texture), static
        Ve, Fe = ear_mesh(side)
        F = np.concatenate([F, Fe + len(V0)])
        FT = np.concatenate([FT, np.full_like(Fe, len(T))])
        V0 = np.concatenate([V0, Ve])
    T = np.concatenate([T, [[0.5 / (grid.nc + 1), 0.5 / grid.nr]]])
    n_static = len(V0) - n_grid + 1  # the pole and the ears
    deltas = np.stack([np.concatenate([D[k], np.zeros((n_static, 3))]) for k in NAMES]).astype(np.float32)
    V0r = np.round(V0, 5)  # exactly what head.obj holds (10 micrometre grid)
    assert len(np.unique(V0r, axis=0)) == len(V0r), "rounding merged vertices"
    write_obj(HERE / "head.obj", V0r, F, T, FT,
              header="patient head skin, generated by make_head.py (head frame, metres)")
    tex = face_texture(grid, V0[:n_grid])
    write_png(HERE / "face.png", tex)
    Vh, Fh = hair_mesh()
    write_obj(HERE / "hair.obj", np.round(Vh, 5), Fh, header="patient hair cap, generated by make_head.py")
    # deltas: round tiny values to exact zeros so the file compresses
    deltas[np.abs(deltas) < 1e-7] = 0
    np.savez_compressed(HERE / "blendshapes.npz", V0=V0r, faces=F.astype(np.int32), names=np.array(NAMES),
                        deltas=deltas)
    (HERE / "patient.xml").write_text(patient_xml())
    print(f"head: {len(V0)} vertices, {len(F)} faces; hair: {len(Vh)} vertices, {len(Fh)} faces; "
          f"{len(NAMES)} blendshapes")


if __name__ == "__main__":
    main()
