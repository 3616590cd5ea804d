"""Lagrange-4 evaluation of velocity and velocity gradient on gridded frames, linear in time.

Scheme (see docs/architecture.md, "Flow evaluation kernel contract"):

- Space: tensor-product 4-point Lagrange interpolation (tricubic Lagrange, 64-node stencil)
  for ``u``; ``A_ij = du_i/dx_j`` is the exact derivative of that same interpolant (the
  JHTDB ``lag4`` / ``fd4lag4``-equivalent pairing). ``u`` is 4th-order accurate
  (error ~ dx^4), ``A`` 3rd-order (~ dx^3). The interpolant is continuous across cells;
  its derivative is not (jumps of order dx^3), as with every local Lagrange scheme.
- Time: linear between the two frames bracketing ``t``. At a frame time (within a relative
  snap tolerance of 1e-9 of the frame interval) only that frame is used, so the result is
  exactly that frame's spatial interpolant.
- Periodic cubic grid, ``n`` nodes per side (any ``n >= 4``), node ``i`` at ``x = i*dx``,
  ``dx = L/n``. Positions may be any finite real: unwrapped, negative, many boxes away.

Kernel level: :func:`grid_eval_point` (numba, no allocation, usable inside ``prange`` loops of
other kernels). Python level: :func:`turbnav.fields.grid_eval` (validated, parallel over points) and
:func:`grid_eval_numpy` (vectorised NumPy reference of the same scheme, for tests and
benchmarks only). :func:`locality_order` sorts points by grid cell so that consecutive
evaluations share cache lines (u+A on 1e5 random points of a 64^3 two-frame window, 1 thread,
measured: kernel on random order ~410 ns/point, on sorted data ~300, in-cache floor ~240;
:func:`turbnav.fields.grid_eval` with its sort, gather and scatter ~325).

Numerical choices
-----------------
- ``fastmath={'contract'}`` only: lets LLVM fuse multiply-adds (measured 15-25 % faster),
  keeps IEEE NaN/inf semantics (no ``nnan``/``ninf``), and keeps every sum in the written
  order (no ``reassoc``), so a given build gives the same bits whatever the thread count and
  whether the kernel is called from :func:`turbnav.fields.grid_eval` or inlined into another kernel.
  ``reassoc``/``arcp`` gave no measurable gain here.
- ``error_model='numpy'``: no ZeroDivisionError branch for ``dt_frame`` (a kernel inside
  ``prange`` cannot raise usefully); callers validate ``dt_frame > 0``.
- Arithmetic in float64 on float32 data.
- :func:`grid_eval_point` is a plain ``@njit`` function, not ``inline='always'``: numba-IR
  inlining would compile its body with the *caller's* flags (a caller with
  ``fastmath=True`` would silently drop its NaN handling). A normal call keeps its own
  flags (LLVM may still inline it; the flags are per instruction), and a test checks that
  the result is bit-identical inside a user's ``prange`` kernel.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._points import as_points as _as_points

__all__ = [
    "grid_eval_point",
    "grid_eval_numpy",
    "locality_order",
    "check_frames",
    "window_time_range",
    "TIME_SNAP",
]

#: relative tolerance (in units of the frame interval) within which a time is treated as
#: exactly a frame time. A time error of 1e-9 frame intervals changes u by at most
#: 1e-9 |u1 - u0|, far below the float32 rounding of the frames (6e-8 |u|); it absorbs the
#: rounding of ``t_first + j*dt_frame`` so that frame times give the frame exactly.
TIME_SNAP = 1e-9

# |position| / dx and |t - t_first| / dt_frame beyond which the kernel returns NaN: past 2^50
# a float64 has no resolution left within a cell, and the int64 conversions stay exact.
_BIG = 2.0**50

_FASTMATH = {"contract"}


@njit(cache=True, inline="always")
def _axis(s, n):
    """Cell fraction and the 4 wrapped stencil indices of scaled coordinate ``s = x/dx``.

    One floor and one (floating) modulo per axis; the 4 indices then need one conditional
    each (compiled to cmov), never a ``%`` in the 64-node loop.
    """
    fl = math.floor(s)
    f = s - fl  # in [0, 1]; may round to exactly 1.0 for tiny negative s, which is harmless
    i0 = int(fl - n * math.floor(fl * (1.0 / n)))
    # fl * (1/n) may round across an integer: one correction either way restores [0, n)
    if i0 >= n:
        i0 -= n
    elif i0 < 0:
        i0 += n
    im = i0 - 1 if i0 > 0 else n - 1
    ip = i0 + 1 if i0 < n - 1 else i0 + 1 - n
    ip2 = i0 + 2 if i0 < n - 2 else i0 + 2 - n
    return f, im, i0, ip, ip2


@njit(cache=True, inline="always")
def _weights(f):
    """Lagrange-4 weights for nodes at offsets -1, 0, 1, 2 from the cell start, fraction f."""
    fm1 = f - 1.0
    fm2 = f - 2.0
    fp1 = f + 1.0
    return (
        -f * fm1 * fm2 * (1.0 / 6.0),
        fp1 * fm1 * fm2 * 0.5,
        -fp1 * f * fm2 * 0.5,
        fp1 * f * fm1 * (1.0 / 6.0),
    )


@njit(cache=True, inline="always")
def _dweights(f, inv_dx):
    """d/dx of the Lagrange-4 weights (per length unit): d/df * (1/dx)."""
    f3 = 3.0 * f * f
    return (
        -(f3 - 6.0 * f + 2.0) * (inv_dx / 6.0),
        (f3 - 4.0 * f - 1.0) * (0.5 * inv_dx),
        -(f3 - 2.0 * f - 2.0) * (0.5 * inv_dx),
        (f3 - 1.0) * (inv_dx / 6.0),
    )


@njit(cache=True, inline="always")
def _row_grad(frames, j0, j1, b0, a, c, iz, iy, ix0, ix1, ix2, ix3, wx, dwx):
    """One stencil row: blend the 2 frames in time, then contract with x weights and their
    derivatives. Returns (sum w v, sum dw v)."""
    v0 = b0 * frames[j0, c, iz, iy, ix0] + a * frames[j1, c, iz, iy, ix0]
    v1 = b0 * frames[j0, c, iz, iy, ix1] + a * frames[j1, c, iz, iy, ix1]
    v2 = b0 * frames[j0, c, iz, iy, ix2] + a * frames[j1, c, iz, iy, ix2]
    v3 = b0 * frames[j0, c, iz, iy, ix3] + a * frames[j1, c, iz, iy, ix3]
    return (
        wx[0] * v0 + wx[1] * v1 + wx[2] * v2 + wx[3] * v3,
        dwx[0] * v0 + dwx[1] * v1 + dwx[2] * v2 + dwx[3] * v3,
    )


@njit(cache=True, inline="always")
def _row_u(frames, j0, j1, b0, a, c, iz, iy, ix0, ix1, ix2, ix3, wx):
    """One stencil row, u only: time blend and x contraction."""
    v0 = b0 * frames[j0, c, iz, iy, ix0] + a * frames[j1, c, iz, iy, ix0]
    v1 = b0 * frames[j0, c, iz, iy, ix1] + a * frames[j1, c, iz, iy, ix1]
    v2 = b0 * frames[j0, c, iz, iy, ix2] + a * frames[j1, c, iz, iy, ix2]
    v3 = b0 * frames[j0, c, iz, iy, ix3] + a * frames[j1, c, iz, iy, ix3]
    return wx[0] * v0 + wx[1] * v1 + wx[2] * v2 + wx[3] * v3


@njit(cache=True, inline="always")
def _pick(w, dw, k):
    """(w[k], dw[k]) for k in 0..3 by selects (a variable tuple index is a jump table)."""
    if k == 0:
        return w[0], dw[0]
    if k == 1:
        return w[1], dw[1]
    if k == 2:
        return w[2], dw[2]
    return w[3], dw[3]


@njit(cache=True, nogil=True, fastmath=_FASTMATH, error_model="numpy")
def grid_eval_point(frames, t_first, dt_frame, inv_dx, t, x, y, z, want_grad, out):
    """u and A at one point from a frame window (numba kernel; no allocation, no raise).

    Parameters
    ----------
    frames : float32[m, 3, nz, ny, nx]
        Frame window, frame ``j`` at time ``t_first + j*dt_frame``; axes (time, component,
        z, y, x); periodic grid with spacing ``dx = 1/inv_dx`` and ``nx, ny, nz >= 4``
        (cubic in the contract: ``nx = ny = nz = n``, ``dx = L/n``).
    t_first, dt_frame : float
        Time of frame 0 and frame interval (simulation time units, ``dt_frame > 0``).
    inv_dx : float
        ``1/dx = n/L`` (per length unit).
    t : float
        Time. **Callers must check that t lies in the window** (``turbnav.fields.grid_eval`` does): outside
        it the kernel clamps to the nearest end frame (no extrapolation, no out-of-bounds
        access) because a kernel in a ``prange`` loop cannot raise usefully.
    x, y, z : float
        Position (length units), any finite real (unwrapped is fine).
    want_grad : bool
        Also compute A.
    out : float64[12]
        ``out[0:3] = u`` (velocity units); if ``want_grad``, ``out[3 + 3*i + j] = du_i/dx_j``
        (per time unit); with ``want_grad`` False ``out[3:12]`` is left untouched.
        Non-finite or absurdly large (> 2^50 cells) positions or times give NaN (no access).
    """
    m = frames.shape[0]
    nz = frames.shape[2]
    ny = frames.shape[3]
    nx = frames.shape[4]
    tau = (t - t_first) / dt_frame
    sx = x * inv_dx
    sy = y * inv_dx
    sz = z * inv_dx
    # "not (a < b)" is also true for NaN: one test rejects NaN, inf and overflow-prone values
    if not (abs(sx) < _BIG and abs(sy) < _BIG and abs(sz) < _BIG and abs(tau) < _BIG and m > 0):
        nout = 12 if want_grad else 3
        for i in range(nout):
            out[i] = np.nan
        return

    # --- time: frame pair (j0, j1) and weight a of frame j1 --------------------------------
    jf = math.floor(tau)
    a = tau - jf
    if a < TIME_SNAP:  # at (or a rounding error past) frame jf
        a = 0.0
    elif a > 1.0 - TIME_SNAP:  # a rounding error before frame jf + 1
        a = 0.0
        jf += 1.0
    j0 = int(jf)
    if j0 < 0:
        j0 = 0
        a = 0.0
    elif j0 >= m - 1:  # at the last frame (or clamped beyond it)
        j0 = m - 1
        a = 0.0
    # with a == 0 the "second" frame is the first one again: 1*v + 0*v == v exactly, never
    # an index past the window, and no branch in the stencil loop
    j1 = j0 + 1 if a != 0.0 else j0
    b0 = 1.0 - a

    # --- space: cell, fractions, wrapped stencil indices, weights ---------------------------
    fx, ix0, ix1, ix2, ix3 = _axis(sx, nx)
    fy, iy0, iy1, iy2, iy3 = _axis(sy, ny)
    fz, iz0, iz1, iz2, iz3 = _axis(sz, nz)
    wx = _weights(fx)
    wy = _weights(fy)
    wz = _weights(fz)

    # Loop order component -> z -> y -> x keeps x (the contiguous axis) innermost: each
    # stencil row is 4 neighbouring floats. Per row the two frames are blended in time first
    # (u is linear in the frame values), then contracted with the x weights; the y and z
    # contractions follow on the row/plane partial sums (separable, ~19 flops per row for
    # u+A). The 4 rows of a plane are unrolled by hand (measured ~10 % faster than a loop
    # indexing tuples, which compiles to a jump table); unrolling the planes too was slower
    # (register spills). The plane index advances with a compare-and-subtract wrap.
    if want_grad:
        dwx = _dweights(fx, inv_dx)
        dwy = _dweights(fy, inv_dx)
        dwz = _dweights(fz, inv_dx)
        for c in range(3):
            au = 0.0
            adx = 0.0
            ady = 0.0
            adz = 0.0
            iz = iz0
            for kz in range(4):
                r0, d0 = _row_grad(frames, j0, j1, b0, a, c, iz, iy0, ix0, ix1, ix2, ix3, wx, dwx)
                r1, d1 = _row_grad(frames, j0, j1, b0, a, c, iz, iy1, ix0, ix1, ix2, ix3, wx, dwx)
                r2, d2 = _row_grad(frames, j0, j1, b0, a, c, iz, iy2, ix0, ix1, ix2, ix3, wx, dwx)
                r3, d3 = _row_grad(frames, j0, j1, b0, a, c, iz, iy3, ix0, ix1, ix2, ix3, wx, dwx)
                pu = wy[0] * r0 + wy[1] * r1 + wy[2] * r2 + wy[3] * r3
                pdx = wy[0] * d0 + wy[1] * d1 + wy[2] * d2 + wy[3] * d3
                pdy = dwy[0] * r0 + dwy[1] * r1 + dwy[2] * r2 + dwy[3] * r3
                wzk, dwzk = _pick(wz, dwz, kz)
                au += wzk * pu
                adx += wzk * pdx
                ady += wzk * pdy
                adz += dwzk * pu
                iz += 1
                if iz >= nz:
                    iz -= nz
            out[c] = au
            out[3 + 3 * c] = adx
            out[4 + 3 * c] = ady
            out[5 + 3 * c] = adz
    else:
        for c in range(3):
            au = 0.0
            iz = iz0
            for kz in range(4):
                r0 = _row_u(frames, j0, j1, b0, a, c, iz, iy0, ix0, ix1, ix2, ix3, wx)
                r1 = _row_u(frames, j0, j1, b0, a, c, iz, iy1, ix0, ix1, ix2, ix3, wx)
                r2 = _row_u(frames, j0, j1, b0, a, c, iz, iy2, ix0, ix1, ix2, ix3, wx)
                r3 = _row_u(frames, j0, j1, b0, a, c, iz, iy3, ix0, ix1, ix2, ix3, wx)
                wzk, dwzk = _pick(wz, wz, kz)
                au += wzk * (wy[0] * r0 + wy[1] * r1 + wy[2] * r2 + wy[3] * r3)
                iz += 1
                if iz >= nz:
                    iz -= nz
            out[c] = au


#: below this many points sorting by cell does not pay
_CHUNK = 256


@njit(cache=True)
def _locality_order(x, y, z, inv_dx, n):
    npts = x.shape[0]
    # key = (z cell, y cell), coarsened so that the histogram stays <= 2^16 bins (a 1024^3
    # grid would otherwise need 1M bins for a handful of points)
    nbins = n * n
    shift = 0
    while (nbins >> shift) > 65536:
        shift += 1
    nb = ((nbins - 1) >> shift) + 1
    key = np.empty(npts, dtype=np.int64)
    count = np.zeros(nb + 1, dtype=np.int64)
    for p in range(npts):
        sy = y[p] * inv_dx
        sz = z[p] * inv_dx
        if abs(sy) < _BIG and abs(sz) < _BIG:
            fy, iy, i0y, _a, _b = _axis(sy, n)
            fz, iz, i0z, _c, _d = _axis(sz, n)
            k = (i0z * n + i0y) >> shift
        else:  # NaN/inf/absurd positions (the kernel returns NaN for them): any valid bin
            k = 0
        key[p] = k
        count[k + 1] += 1
    for k in range(nb):
        count[k + 1] += count[k]
    order = np.empty(npts, dtype=np.int64)
    for p in range(npts):  # stable counting sort
        k = key[p]
        order[count[k]] = p
        count[k] += 1
    return order


def locality_order(x, y, z, box_size: float, n: int) -> np.ndarray:
    """Permutation of points sorted by (z, y) grid cell (stable counting sort, O(N + n^2)).

    Evaluating points in this order lets consecutive stencils share cache lines (a 64^3
    two-frame window is 6 MB, beyond L2). The gain needs the point data itself in that order:
    :func:`turbnav.fields.grid_eval` gathers sorted copies, evaluates sequentially and scatters back;
    looping over ``order[q]`` inside a kernel instead turns the per-point reads and writes
    into random accesses and loses most of the gain. An integrator can permute its swimmer
    arrays by this order now and then (swimmers move slowly; results never depend on order).

    Parameters: positions (length units, float64 arrays), box size L and grid points n.
    Returns int64 array of length N. Non-finite positions are put in the first bin.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    z = np.ascontiguousarray(z, dtype=np.float64)
    return _locality_order(x, y, z, float(n) / float(box_size), int(n))


def check_frames(frames) -> np.ndarray:
    """Validate a frame window: float32, shape (m >= 1, 3, n, n, n) with n >= 4. Returns it.

    No copy is made (a window can be large); non-contiguous windows work but compile a
    separate kernel specialisation and run slower.
    """
    if not isinstance(frames, np.ndarray):
        raise TypeError(f"frames must be a numpy array, got {type(frames).__name__}")
    if frames.dtype != np.float32:
        raise TypeError(f"frames must be float32, got {frames.dtype}")
    if frames.ndim != 5 or frames.shape[1] != 3 or frames.shape[0] < 1:
        raise ValueError(f"frames must have shape (m >= 1, 3, n, n, n); got {frames.shape}")
    nz, ny, nx = frames.shape[2:]
    if not (nz == ny == nx):
        raise ValueError(f"frames must be cubic (nz = ny = nx); got {frames.shape[2:]}")
    if nx < 4:
        raise ValueError(f"Lagrange-4 needs n >= 4 grid points per side; got n = {nx}")
    return frames


def window_time_range(t_first: float, dt_frame: float, m: int) -> tuple[float, float]:
    """Times covered by a window of m frames: ``(t_first, t_first + (m-1) dt_frame)``."""
    return (float(t_first), float(t_first + (m - 1) * dt_frame))


def _check_scalars(t_first, dt_frame, L):
    if not (np.isfinite(t_first) and np.isfinite(dt_frame) and dt_frame > 0):
        raise ValueError(f"need finite t_first and dt_frame > 0; got {t_first}, {dt_frame}")
    if not (np.isfinite(L) and L > 0):
        raise ValueError(f"box size L must be finite and > 0; got {L}")


def _prepare(frames, t_first, dt_frame, L, t, x, y, z):
    """Shared validation of grid_eval / grid_eval_numpy; returns contiguous float64 arrays."""
    frames = check_frames(frames)
    t_first = float(t_first)
    dt_frame = float(dt_frame)
    L = float(L)
    _check_scalars(t_first, dt_frame, L)
    t, x, y, z = _as_points(t, x, y, z)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(z))):
        raise ValueError("positions must be finite")
    if x.size:
        far = max(float(np.max(np.abs(x))), float(np.max(np.abs(y))), float(np.max(np.abs(z))))
        if far * frames.shape[4] / L >= _BIG:
            # the kernel returns NaN there; at the Python level that is an error, not data
            raise ValueError(f"position {far:.6g} is too far from the origin: allowed "
                             f"|x|, |y|, |z| < 2^50 grid spacings = {_BIG * L / frames.shape[4]:.6g} "
                             "(beyond, a float64 cannot resolve a grid cell)")
    m = frames.shape[0]
    lo, hi = window_time_range(t_first, dt_frame, m)
    if t.size:
        tmin = float(np.min(t))
        tmax = float(np.max(t))
        tol = TIME_SNAP * dt_frame
        if not (np.all(np.isfinite(t)) and tmin >= lo - tol and tmax <= hi + tol):
            bad = tmin if not (tmin >= lo - tol) else tmax
            if not np.all(np.isfinite(t)):
                bad = t[~np.isfinite(t)][0]
            raise ValueError(
                f"time {bad!r} is outside the frame window: allowed t in [{lo!r}, {hi!r}] "
                f"({m} frames from t_first={t_first!r} every dt_frame={dt_frame!r})"
            )
    return frames, t_first, dt_frame, L, t, x, y, z


def _np_weights(f, inv_dx):
    fm1 = f - 1.0
    fm2 = f - 2.0
    fp1 = f + 1.0
    w = np.stack([-f * fm1 * fm2 / 6.0, fp1 * fm1 * fm2 / 2.0, -fp1 * f * fm2 / 2.0, fp1 * f * fm1 / 6.0])
    f3 = 3.0 * f * f
    dw = np.stack(
        [-(f3 - 6.0 * f + 2.0) / 6.0, (f3 - 4.0 * f - 1.0) / 2.0, -(f3 - 2.0 * f - 2.0) / 2.0, (f3 - 1.0) / 6.0]
    ) * inv_dx
    return w, dw


def grid_eval_numpy(frames, t_first, dt_frame, L, t, x, y, z, want_grad=True, block=8192):
    """NumPy-vectorised reference of :func:`turbnav.fields.grid_eval` (same scheme and validation).

    For tests and benchmarks only (tens of times slower). Written independently of the
    kernel: integer ``%`` wrapping, fancy-index gathers of the whole 4x4x4 stencil and
    ``einsum`` contractions, in blocks of ``block`` points to bound memory.
    """
    frames, t_first, dt_frame, L, t, x, y, z = _prepare(frames, t_first, dt_frame, L, t, x, y, z)
    m = frames.shape[0]
    n = frames.shape[4]
    inv_dx = n / L
    npts = x.shape[0]
    u = np.empty((3, npts))
    A = np.empty((3, 3, npts)) if want_grad else None
    offs = np.arange(-1, 3)
    comp = np.arange(3)[:, None, None, None, None]
    for s0 in range(0, npts, block):
        sl = slice(s0, min(npts, s0 + block))
        tau = (t[sl] - t_first) / dt_frame
        jf = np.floor(tau)
        a = tau - jf
        up = a > 1.0 - TIME_SNAP
        jf = np.where(up, jf + 1.0, jf)
        a = np.where((a < TIME_SNAP) | up, 0.0, a)
        j0 = jf.astype(np.int64)
        a = np.where((j0 < 0) | (j0 >= m - 1), 0.0, a)
        j0 = np.clip(j0, 0, m - 1)
        j1 = np.where(a != 0.0, j0 + 1, j0)
        idx = []
        ws = []
        dws = []
        for q in (x[sl], y[sl], z[sl]):
            s = q * inv_dx
            fl = np.floor(s)
            f = s - fl
            i0 = fl.astype(np.int64) % n
            idx.append((i0[None, :] + offs[:, None]) % n)  # (4, Nb)
            w, dw = _np_weights(f, inv_dx)
            ws.append(w)
            dws.append(dw)
        ix, iy, iz = idx
        def gather(j, ix=ix, iy=iy, iz=iz):  # (3, 4z, 4y, 4x, Nb)
            return frames[
                j[None, None, None, None, :],
                comp,
                iz[None, :, None, None, :],
                iy[None, None, :, None, :],
                ix[None, None, None, :, :],
            ].astype(np.float64)
        v = (1.0 - a) * gather(j0) + a * gather(j1)
        wx, wy, wz = ws
        u[:, sl] = np.einsum("czyxn,zn,yn,xn->cn", v, wz, wy, wx)
        if want_grad:
            dwx, dwy, dwz = dws
            A[:, 0, sl] = np.einsum("czyxn,zn,yn,xn->cn", v, wz, wy, dwx)
            A[:, 1, sl] = np.einsum("czyxn,zn,yn,xn->cn", v, wz, dwy, wx)
            A[:, 2, sl] = np.einsum("czyxn,zn,yn,xn->cn", v, dwz, wy, wx)
    return u, A
