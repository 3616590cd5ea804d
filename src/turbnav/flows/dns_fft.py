"""Batched 3-D real FFTs of the DNS: pyfftw (FFTW) plans, pruned by the 2/3 truncation, or
``scipy.fft``; and the padded allocation of the solver's large arrays.
"""

from __future__ import annotations

import os

# pyfftw's FFTW is threaded with its own OpenMP runtime, which reads this at load time.
# Passive waiting makes idle FFT workers sleep instead of spinning between transforms: on
# the project's 2 shared cores, spinning workers made 2-thread steps 1.5-3x slower than
# 1-thread ones whenever another process held a core (passive: as fast as 1 thread under
# contention, and as fast as spinning on an idle machine). A value set by the user wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402

__all__ = ["BatchedFFT", "alloc_padded", "have_pyfftw"]


def have_pyfftw() -> bool:
    try:
        import pyfftw  # noqa: F401
    except ImportError:
        return False
    return True


def alloc_padded(m: int, shape: tuple, dtype) -> np.ndarray:
    """Zeroed array (m, *shape) whose component stride is padded by 1600 bytes.

    Why: at n = 64 one component is exactly 2 MiB (real) or 528 x 4 KiB (complex half
    spectrum), so the 6-9 component streams of a fused kernel map onto the same cache sets
    and thrash; the padding made the curl kernel ~7x faster (6 ms -> 0.65 ms at 64^3). The
    base is SIMD-aligned (pyfftw) and 1600 bytes keeps every component aligned too.
    """
    dtype = np.dtype(dtype)
    size = int(np.prod(shape))
    pad = 1600 // dtype.itemsize
    try:
        import pyfftw

        base = pyfftw.empty_aligned((m, size + pad), dtype=dtype)
    except ImportError:
        base = np.empty((m, size + pad), dtype=dtype)
    base[...] = 0
    return base[:, :size].reshape((m,) + tuple(shape))


class BatchedFFT:
    """Batched 3-D real transforms over axes (1, 2, 3), unnormalised both ways.

    ``inv6()`` transforms ``spec6`` (6 components) into physical space (times n^3);
    ``fwd3()`` transforms ``phys3`` into spectral space; ``inv3(uh)`` gives the physical
    velocity (normalised). With pyfftw the returned arrays are the plans' own buffers: use
    them before the next call.

    ``k_cut`` (pyfftw only; ``pruned`` tells whether it is in force): the spectral arrays
    are only nonzero, resp. only needed, at ``|k| < k_cut``, so each transform is done as
    three passes of 1-D transforms that skip the lines that are all zero (inverse) or whose
    output is discarded (forward): with ``K = {|k_i| < k_cut}``, the inverse does kz on
    ``ky in K, kx in K`` (4/9 of the lines at k_cut = n/3), ky on ``kx in K`` (2/3), then
    the full c2r along x; the forward does the reverse. The passes are the ones a full
    FFTW 3-D plan makes, so the values agree with it to round-off (bit for bit in the
    cases measured). Contract in pruned mode: ``inv6()`` overwrites ``spec6`` at
    ``kx < mx`` (the ``mx`` columns with ``kx < k_cut``) and never writes the other
    columns, so zeros put there stay; ``fwd3()`` is valid at ``|k_i| < k_cut`` only (other
    entries hold partial transforms). Full plans: ``inv6()`` may destroy all of ``spec6``
    (``mx`` = n//2+1). Why pruned: ~25 % fewer FFT operations per RK4 step
    (``benchmarks/bench_dns_fft.py``).
    """

    def __init__(self, n: int, threads: int, backend: str, k_cut: float | None = None):
        self.n, self.nh, self.threads = n, n // 2 + 1, int(threads)
        self._k_cut = k_cut
        if backend == "auto":
            backend = "pyfftw" if have_pyfftw() else "scipy"
        self.backend = backend
        self.pruned = backend == "pyfftw" and k_cut is not None
        self.mx = self.nh
        sp6, sp3, ph3, ph6 = (6, n, n, self.nh), (3, n, n, self.nh), (3, n, n, n), (6, n, n, n)
        if backend == "pyfftw":
            import pyfftw

            self.spec6 = alloc_padded(6, sp6[1:], "complex128")
            self._phys6 = alloc_padded(6, ph6[1:], "float64")
            self.phys3 = alloc_padded(3, ph3[1:], "float64")
            self._spec3 = alloc_padded(3, sp3[1:], "complex128")
            self._spec3b = alloc_padded(3, sp3[1:], "complex128")
            self._phys3b = alloc_padded(3, ph3[1:], "float64")
            kw = dict(threads=self.threads)
            # FFTW_ESTIMATE: the plan (hence every bit of the result) does not depend on
            # timing measurements, which FFTW_MEASURE plans do.
            est = ("FFTW_ESTIMATE",)
            if self.pruned:
                self._plans_pruned(n, float(k_cut), kw, est)
            else:
                self._p_inv6 = pyfftw.FFTW(
                    self.spec6,
                    self._phys6,
                    direction="FFTW_BACKWARD",
                    flags=est + ("FFTW_DESTROY_INPUT",),
                    axes=(1, 2, 3),
                    **kw,
                )
                self._p_fwd3 = pyfftw.FFTW(
                    self.phys3,
                    self._spec3,
                    direction="FFTW_FORWARD",
                    flags=est,
                    axes=(1, 2, 3),
                    **kw,
                )
            self._p_inv3 = pyfftw.FFTW(
                self._spec3b,
                self._phys3b,
                direction="FFTW_BACKWARD",
                flags=est + ("FFTW_DESTROY_INPUT",),
                axes=(1, 2, 3),
                **kw,
            )
        elif backend == "scipy":
            self.spec6 = alloc_padded(6, sp6[1:], np.complex128)
            self.phys3 = alloc_padded(3, ph3[1:], np.float64)
        else:
            raise ValueError(f"unknown FFT backend {backend!r}")

    def _plans_pruned(self, n, k_cut, kw, est):
        import pyfftw

        k = np.fft.fftfreq(n, 1.0 / n)
        keep = np.abs(k) < k_cut
        lo = int(np.argmin(keep))  # first dropped index: keep = [0, lo) and [hi, n)
        hi = n - int(np.argmin(keep[::-1]))
        if keep[lo:hi].any() or not keep[:lo].all() or not keep[hi:].all():
            raise AssertionError("kept wavenumbers are not two contiguous blocks")
        mx = lo  # kx = 0 .. mx-1
        blocks = [slice(0, lo)] + ([slice(hi, n)] if hi < n else [])
        # in place on spec6 (an out-of-place chain that left spec6 intact was measured
        # ~25 % slower than the full 3-D plan at 128^3: the extra memory traffic); the last
        # pass (1-D c2r) preserves its input, so the columns kx >= mx keep their zeros
        self.mx = mx
        bw = "FFTW_BACKWARD"
        s6 = self.spec6
        self._inv_plans = [
            pyfftw.FFTW(
                s6[:, :, b, :mx], s6[:, :, b, :mx], axes=(1,), direction=bw, flags=est, **kw
            )
            for b in blocks
        ]
        self._inv_plans.append(
            pyfftw.FFTW(s6[..., :mx], s6[..., :mx], axes=(2,), direction=bw, flags=est, **kw)
        )
        self._inv_plans.append(
            pyfftw.FFTW(s6, self._phys6, axes=(3,), direction=bw, flags=est, **kw)
        )
        fw = "FFTW_FORWARD"
        s3 = self._spec3
        self._fwd_plans = [
            pyfftw.FFTW(self.phys3, s3, axes=(3,), direction=fw, flags=est, **kw),
            pyfftw.FFTW(s3[..., :mx], s3[..., :mx], axes=(2,), direction=fw, flags=est, **kw),
        ] + [
            pyfftw.FFTW(
                s3[:, :, b, :mx], s3[:, :, b, :mx], axes=(1,), direction=fw, flags=est, **kw
            )
            for b in blocks
        ]

    def with_threads(self, threads: int) -> "BatchedFFT":
        """The same transforms planned for ``threads`` threads, every buffer a copy of this
        one's (a solver keeps state in them between steps: ``spec6`` after an RK4 step).
        The plans split the same 1-D transforms over the threads, so the results do not
        change with the count (a whole default DNS on 1 and on 2 threads wrote the same
        store bit for bit, docs/history/2026-12-25-cold-workflow-states.md)."""
        new = BatchedFFT(self.n, threads, self.backend, self._k_cut)
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray):
                np.copyto(vars(new)[name], value)
        return new

    def inv6(self) -> np.ndarray:
        if self.backend == "pyfftw":
            if self.pruned:
                for p in self._inv_plans:
                    p.execute()
            else:
                self._p_inv6.execute()
            return self._phys6
        import scipy.fft as sf

        return sf.irfftn(
            self.spec6, s=(self.n,) * 3, axes=(1, 2, 3), norm="forward", workers=self.threads
        )

    def fwd3(self) -> np.ndarray:
        if self.backend == "pyfftw":
            if self.pruned:
                for p in self._fwd_plans:
                    p.execute()
            else:
                self._p_fwd3.execute()
            return self._spec3
        import scipy.fft as sf

        return sf.rfftn(self.phys3, axes=(1, 2, 3), workers=self.threads)

    def inv3(self, uh: np.ndarray) -> np.ndarray:
        """Physical velocity (3, n, n, n) float64 of the spectral state (a new array)."""
        scale = 1.0 / self.n**3
        if self.backend == "pyfftw":
            self._spec3b[...] = uh
            self._p_inv3.execute()
            return self._phys3b * scale
        import scipy.fft as sf

        return sf.irfftn(uh, s=(self.n,) * 3, axes=(1, 2, 3), workers=self.threads)
