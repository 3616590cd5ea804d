"""A local emulator of the JHTDB point-query service, for the real client (127.0.0.1 only).

:class:`JHTDBEmulator` is an HTTP server that speaks the wire protocol of the service as the
official client (``givernylocal`` 3.6) uses it, and answers from a turbnav flow store:

* ``GET /metadata/jhtdb_config.json``: the client's metadata JSON (what ``turb_dataset``
  reads through ``json_url``), describing one dataset (default title
  ``isotropic1024coarse``) with the store's grid and time range.
* ``POST /turbulence-svc/values?authToken=...&dataset=...&function=GetVariable&var=velocity
  &t=...&sint=...&sop=...&tint=...&timepoint_end=-999.9&delta_t=-999.9``, body the points as
  the client formats them (``"%.8f"``, tab between coordinates, newline between points):
  a JSON array of rows, one per point, the values float32 as the service sends them
  (columns ``ux uy uz`` for ``sop=field``, ``duxdx duxdy ... duzdz`` = ``A_ij = du_i/dx_j``
  row-major for ``sop=gradient``). Errors are HTTP errors with a JSON body
  ``{"description": [...]}``, which the client turns into ``Exception("HTTP Error <code>:
  ...")``. A missing or unknown token is answered 401 (its description names the token, as
  the service's does; the emulator's own log lines and statistics never contain it).
* ``GET /stats``: the counters of :meth:`JHTDBEmulator.stats` as JSON.

Methods (definitions of the JHTDB documentation, "Spatial and Temporal Methods"):

* space, ``sop=field``: ``lag4``, 4-point Lagrange interpolation along each axis (nodes
  ``i-1 .. i+2`` around the cell ``i = floor(x/dx)``: a 64-node stencil), evaluated by the
  library's Lagrange-4 kernel (:func:`turbnav.flows.fields.grid_eval`, which implements exactly
  that scheme); ``none``, the value at the nearest grid node.
* space, ``sop=gradient``: ``fd4lag4``, the 4th-order centred finite difference
  ``(f[i-2] - 8 f[i-1] + 8 f[i+1] - f[i+2]) / (12 dx)`` on the grid (computed in float64,
  kept as float32 fields), then ``lag4`` of those values; ``fd4noint``, the finite
  difference at the nearest node.
* time, ``tint=none``: the nearest stored frame (``floor(s + 1/2)`` of the frame coordinate
  ``s``). ``tint=pchip``: the JHTDB's cubic Hermite interpolation between the frames ``n``,
  ``n+1`` around ``t`` with centred-difference slopes, ``f(t) = a + b w + c w^2 +
  d w^2 (w - 1)``, ``w = (t - t_n)/dt``, ``a = f_n``, ``b = (f_{n+1} - f_{n-1})/2``,
  ``c = (f_{n+1} - 2 f_n + f_{n-1})/2``, ``d = (-f_{n-1} + 3 f_n - 3 f_{n+1} + f_{n+2})/2``
  (four frames; not the monotone Fritsch-Carlson slopes of ``scipy``'s ``PchipInterpolator``).
  In the first and last interval the missing frame is the linear extrapolation of the two
  nearest (one-sided slope there): an emulator choice, the service's behaviour at the ends of
  its time range is not documented. A time within 1e-9 frame intervals of a frame gives the
  frame.

Other methods the client accepts (lag6, lag8, m1q4, m2q8, fd6noint, ...) are answered 400.

Rehearsal option (``gradient_scheme="lag4"``, ``--gradient-scheme lag4``; not the service's
numerics): ``sop=gradient`` is answered with the exact derivative of the lag4 interpolant
(the library's own Lagrange-4 gradient, :func:`turbnav.flows.fields.grid_eval`) instead of
the finite differences, for both gradient methods (fd4noint: at the nearest node). With
``tint=none`` at the stored frames (``flow.jhtdb.time_method: linear``) the answers are then
turbnav's own evaluation of the store rounded to float32, so a run through the client can
be compared with the same run on the store to the round-off of the wire format.

Coordinates and time: the JHTDB box is ``[0, 2 pi)^3`` with periodic images (points are taken
modulo 2 pi, as by the service); a store of box ``L`` maps by ``x_store = x * L / (2 pi)``,
velocities by ``u = u_store * 2 pi / L`` and gradients unchanged (1/time), so the answers are
the store's flow in a 2 pi box (identity for the DNS stores, whose box is 2 pi). Dataset time
is store time minus ``time_offset`` (default 0: the store's own times; the time range is
``[t_first, t_last]`` of the store minus the offset, the frame interval the store's
``frame_interval``). :meth:`JHTDBEmulator.client_block` gives the ``flow.jhtdb`` keys of that
dataset for a turbnav config (address, times, the store's flow card in dataset units).

Faults (:class:`FaultPlan`, deterministic for a given seed and request order): latency (fixed
plus uniform jitter), rate limiting (a token bucket of requests per second, answered 429 or
503 with ``Retry-After``), and per data request, by a probability or at scheduled request
indices (0-based, in order of arrival): ``503``, ``500``, ``429`` (with ``Retry-After``),
``timeout`` (the server holds the request past the client's timeout and closes without an
answer), ``drop`` (headers and part of the body, then the socket is closed), ``truncate`` (a
complete HTTP response whose JSON is cut short), ``malformed`` (a complete, parseable answer
that is wrong: a missing row, the service's missing-value placeholder, an HTML page; or NaN).
Faults and the throughput limit (``points_per_s``) apply to data requests only, except
``metadata_faults``: kinds (``503``, ``drop``) for the first metadata requests in turn.

The service's numerics are :mod:`turbnav.jhtdb.emulator_service`, the faults
:mod:`turbnav.jhtdb.emulator_faults`; this module is the server and re-exports their public
names.

Counters (:meth:`JHTDBEmulator.stats`, ``GET /stats``, ``stats_path``): requests, points
requested and served, intact answers, distinct and duplicate answers (an answer to a request
already answered intact), faults injected by kind, rate-limited and refused requests.
``answers_log``: one line per intact answer sent (``key<TAB>points<TAB>sop<TAB>tint<TAB>t``),
the key being the one the client's answer cache stores it under
(:func:`turbnav.jhtdb.cache.key_of_text`): which answers were lost or served twice.
"""

from __future__ import annotations

import json
import logging
import math
import os
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import numpy as np

from turbnav.flows.store import read_flow_card
from turbnav.jhtdb.cache import key_of_text
from turbnav.jhtdb.emulator_faults import (
    FAULT_KINDS,
    MALFORMED_KINDS,
    METADATA_FAULT_KINDS,
    SPREAD_KINDS,
    FaultPlan,
    TokenBucket,
    malformed_answer,
)
from turbnav.jhtdb.emulator_service import (
    FIELD_METHODS,
    GRADIENT_METHODS,
    GRADIENT_SCHEMES,
    MISSING,
    TESTING_TOKEN,
    TIME_SNAP,
    TWO_PI,
    StoreService,
    metadata_json,
)
from turbnav.jhtdb.errors import REDACTED, redact

__all__ = [
    "FAULT_KINDS",
    "GRADIENT_SCHEMES",
    "MALFORMED_KINDS",
    "METADATA_FAULT_KINDS",
    "METADATA_PATH",
    "SPREAD_KINDS",
    "FaultPlan",
    "JHTDBEmulator",
    "StoreService",
    "metadata_json",
]

METADATA_PATH = "/metadata/jhtdb_config.json"
VALUES_PATH = "/turbulence-svc/values"
STATS_PATH = "/stats"
_log = logging.getLogger("turbnav.jhtdb.emulator")


# ---------------------------------------------------------------------------------------------
# the server
# ---------------------------------------------------------------------------------------------


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    emu = None

    def handle_error(self, request, client_address):
        # the default prints a traceback to stderr; keep it in the (redacted) log instead
        import traceback

        if self.emu is not None:
            self.emu._emit("[jhtdb-emulator] handler error: " + traceback.format_exc(limit=4))


class _Reply(Exception):
    """An HTTP error answer (status, description)."""

    def __init__(self, status: int, description: str, headers=None):
        super().__init__(description)
        self.status, self.description, self.headers = status, description, headers or {}


class JHTDBEmulator:
    """The emulator (see the module docstring): a threaded HTTP server on 127.0.0.1.

    Parameters
    ----------
    store : flow store path (or opened store) the answers come from.
    tokens : the tokens accepted (non-empty); the public testing token is accepted too when
        ``accept_testing_token`` (with its 4096-point limit).
    dataset : the dataset title served.
    faults : :class:`FaultPlan` (default: none).
    port : 0 picks a free port (:attr:`url` tells which).
    time_offset : dataset time = store time - time_offset.
    log : callable taking one line per request (redacted); default the
        ``turbnav.jhtdb.emulator`` logger at INFO.
    stats_path : JSON file the counters are written to (at most every ``stats_every_s``
        and at :meth:`stop`).
    gradient_scheme : ``"fd4"`` (the service's) or ``"lag4"`` (rehearsals; module docstring).
    answers_log : file one line per intact answer is appended to (module docstring).

    Use as a context manager, or :meth:`start` / :meth:`stop`; :meth:`serve_forever` blocks.
    """

    def __init__(
        self,
        store,
        *,
        tokens,
        dataset: str = "isotropic1024coarse",
        faults: FaultPlan | None = None,
        host: str = "127.0.0.1",
        port: int = 0,
        time_offset: float = 0.0,
        accept_testing_token: bool = True,
        max_points: int = 2_000_000,
        log=None,
        stats_path=None,
        stats_every_s: float = 1.0,
        gradient_scheme: str = "fd4",
        answers_log=None,
    ):
        if host not in ("127.0.0.1", "localhost", "::1"):
            raise ValueError(f"the emulator listens on the loopback interface only, not {host!r}")
        toks = {str(t) for t in ([tokens] if isinstance(tokens, str) else tokens) if str(t)}
        if not toks:
            raise ValueError("the emulator needs at least one accepted token")
        self.__tokens = frozenset(toks)
        self._accept_testing = bool(accept_testing_token)
        self.dataset = str(dataset)
        self.faults = faults or FaultPlan()
        self.service = StoreService(store, time_offset=time_offset, gradient_scheme=gradient_scheme)
        self._answers_log = None if answers_log is None else Path(answers_log)
        self._answers_lock = threading.Lock()
        self._metadata_index = 0
        self.max_points = int(max_points)
        self._log = log
        self._stats_path = None if stats_path is None else Path(stats_path)
        self._stats_every = float(stats_every_s)
        self._stats_written = -math.inf
        self._store_label = str(store) if isinstance(store, (str, os.PathLike)) else "<store>"
        self._lock = threading.Lock()  # counters
        self._compute = threading.Lock()  # the store and the numba kernels: one at a time
        self._slots = threading.BoundedSemaphore(int(self.faults.slots))
        self._bucket = (
            None
            if self.faults.rate_limit_rps is None
            else TokenBucket(
                self.faults.rate_limit_rps,
                self.faults.burst or max(1.0, self.faults.rate_limit_rps),
            )
        )
        self._stopping = threading.Event()
        self._answered_keys: set[str] = set()
        self._index = 0
        self._t0 = time.time()
        self._c = {
            "requests": 0,
            "data_requests": 0,
            "metadata_requests": 0,
            "answered": 0,
            "points_requested": 0,
            "points_served": 0,
            "distinct_answers": 0,
            "duplicate_answers": 0,
            "rate_limited": 0,
            "auth_failures": 0,
            "bad_requests": 0,
            "in_flight": 0,
            "max_in_flight": 0,
            "compute_s": 0.0,
        }
        self._faults = {k: 0 for k in FAULT_KINDS}
        lo, hi = self.service.t_range
        self._metadata = json.dumps(
            metadata_json(self.dataset, self.service.n, lo, hi, self.service.m)
        ).encode()
        self._server = _Server((host, int(port)), self._handler_class())
        self._server.emu = self
        self._thread = None

    def __repr__(self) -> str:
        return f"JHTDBEmulator({self.url!r}, dataset={self.dataset!r}, tokens=<redacted>)"

    # -- addresses and settings ------------------------------------------------------------
    @property
    def url(self) -> str:
        """The service address to give the client (``flow.jhtdb.service_url``)."""
        host, port = self._server.server_address[:2]
        return f"http://{host}:{port}"

    @property
    def metadata_url(self) -> str:
        """The metadata address (``flow.jhtdb.metadata_url``, the client's ``json_url``)."""
        return self.url + METADATA_PATH

    def client_block(self) -> dict:
        """The ``flow.jhtdb`` keys of a turbnav config that use this emulator: its addresses,
        the dataset title and, as ``constants``, the dataset's grid and times and (when the
        store has a flow card) the card's physical constants in dataset units."""
        svc = self.service
        lo, hi = svc.t_range
        c = {
            "grid_n": svc.n,
            "box_size": TWO_PI,
            "dt_frame": svc.dt,
            "t_start": lo,
            "t_end": hi,
            "time_steps": svc.m,
        }
        try:
            card = read_flow_card(svc.flow.ds)
        except (KeyError, ValueError, TypeError):
            card = None
        if card:
            s = TWO_PI / svc.L  # dataset length per store length
            dims = {  # powers of the length scale; time is not scaled
                "nu": 2,
                "u_prime": 1,
                "epsilon": 2,
                "eta": 1,
                "tau_eta": 0,
                "taylor_lambda": 1,
                "Re_lambda": 0,
                "integral_length": 1,
                "T_L": 0,
                "T_E": 0,
                "k_max": -1,
            }
            for k, p in dims.items():
                v = card.get(k)
                if isinstance(v, (int, float)) and math.isfinite(v):
                    c[k] = float(v) * s**p
                elif k == "T_E":
                    c[k] = None
        return {
            "dataset": self.dataset,
            "service_url": self.url,
            "metadata_url": self.metadata_url,
            "constants": c,
        }

    # -- lifecycle -------------------------------------------------------------------------
    def warm_up(self) -> None:
        """Evaluate every served method once (compiles or loads the interpolation kernel, a
        minute or more on a cold numba cache), so that no client request waits for it."""
        lo, _ = self.service.t_range
        p = np.full((300, 3), 0.5)  # more than one chunk: the sorted path is compiled too
        with self._compute:
            for sop, methods in (("field", FIELD_METHODS), ("gradient", GRADIENT_METHODS)):
                for sint in methods:
                    self.service.answer(sop, sint, "pchip", lo, p[:1])
                    self.service.answer(sop, sint, "none", lo, p)

    def start(self) -> JHTDBEmulator:
        if self._thread is None:
            self._thread = threading.Thread(
                target=self._server.serve_forever, name="jhtdb-emulator", daemon=True
            )
            self._thread.start()
        return self

    def serve_forever(self) -> None:
        self._server.serve_forever()

    def stop(self) -> None:
        self._stopping.set()
        self._server.shutdown()
        self._server.server_close()
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
        self._write_stats(force=True)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    # -- counters --------------------------------------------------------------------------
    def stats(self) -> dict:
        """A snapshot of the counters (JSON-serialisable; no token in it)."""
        with self._lock:
            out = dict(self._c)
            out["faults"] = dict(self._faults)
        out["faults_total"] = sum(out["faults"].values())
        out["uptime_s"] = time.time() - self._t0
        out["dataset"] = self.dataset
        return out

    def _count(self, **inc) -> None:
        with self._lock:
            for k, v in inc.items():
                self._c[k] += v

    def _write_stats(self, force: bool = False) -> None:
        if self._stats_path is None:
            return
        now = time.monotonic()
        if not force and now - self._stats_written < self._stats_every:
            return
        self._stats_written = now
        tmp = self._stats_path.with_name(f".{self._stats_path.name}.tmp-{os.getpid()}")
        tmp.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(self.stats(), indent=1, sort_keys=True))
        os.replace(tmp, self._stats_path)

    def _log_answer(self, key: str, npts: int, query: dict) -> None:
        if self._answers_log is None:
            return
        line = f"{key}\t{npts}\t{query.get('sop', '')}\t{query.get('tint', '')}\t{query.get('t', '')}\n"
        with self._answers_lock, open(self._answers_log, "a") as fh:
            fh.write(line)

    def _emit(self, line: str) -> None:
        text = self._redact(line)
        if self._log is None:
            _log.info("%s", text)
        else:
            self._log(text)

    def _redact(self, text: str, *others: str) -> str:
        s = redact(str(text))
        for tok in (*self.__tokens, *others):
            if tok:
                s = s.replace(tok, REDACTED)
        return s

    def _token_ok(self, token: str) -> bool:
        return token in self.__tokens or (self._accept_testing and token == TESTING_TOKEN)

    # -- requests --------------------------------------------------------------------------
    def _values(self, query: dict, body: str) -> tuple[np.ndarray, str, int]:
        """Validate one values request; ``(answer float32 (N, C), answer key, N)``."""
        token = query.get("authToken", "")
        if not token or not self._token_ok(token):
            self._count(auth_failures=1)
            # the service names the token it rejects (the client puts it in its exception)
            raise _Reply(401, f"authorization token {token} is not valid")
        q = lambda k: query.get(k, "")  # noqa: E731
        if q("dataset") != self.dataset:
            raise _Reply(400, f"'{q('dataset')}' is not a valid dataset title: [{self.dataset}]")
        if q("var") != "velocity" or q("function") != "GetVariable":
            raise _Reply(400, f"'{q('var')}' is not a valid variable: [velocity]")
        sop, sint, tint = q("sop"), q("sint"), q("tint")
        allowed = {"field": FIELD_METHODS, "gradient": GRADIENT_METHODS}
        if sop not in allowed:
            raise _Reply(400, f"'{sop}' is not an emulated spatial operator: [field, gradient]")
        if sint not in allowed[sop]:
            raise _Reply(
                400,
                f"'{sint}' is not an emulated spatial method for '{sop}' "
                f"(the emulator serves {', '.join(allowed[sop])})",
            )
        if tint not in ("none", "pchip"):
            raise _Reply(400, f"'{tint}' is not a valid temporal method: [none, pchip]")
        try:
            t = float(q("t"))
            option = (float(q("timepoint_end") or MISSING), float(q("delta_t") or MISSING))
        except ValueError:
            raise _Reply(400, f"'{q('t')}' is not a valid time") from None
        if option != (MISSING, MISSING):
            raise _Reply(400, "time series queries (timepoint_end, delta_t) are not emulated")
        lo, hi = self.service.t_range
        tol = TIME_SNAP * self.service.dt
        if not (math.isfinite(t) and lo - tol <= t <= hi + tol):
            raise _Reply(400, f"{t} is not a valid time: must be in the range of [{lo}, {hi}]")
        lines = body.split("\n") if body else []
        try:
            pts = np.array(body.split(), dtype=np.float64)
        except ValueError:
            raise _Reply(400, "points are not numbers") from None
        if not lines or pts.size != 3 * len(lines) or not np.all(np.isfinite(pts)):
            raise _Reply(400, "points must be N lines of 3 tab-separated numbers")
        npts = len(lines)
        limit = 4096 if token == TESTING_TOKEN else self.max_points
        if npts > limit:
            raise _Reply(400, f"too many points queried, please limit to <= {limit:,}")
        self._count(points_requested=npts)
        # the client cache's key of this request (dataset, var, operator, methods, the time
        # as the URL carries it, the points as sent)
        key = key_of_text([self.dataset, "velocity", sop, sint, tint, q("t")], body)
        t0 = time.perf_counter()
        with self._compute:
            vals = self.service.answer(sop, sint, tint, t, pts.reshape(npts, 3))
        self._count(compute_s=time.perf_counter() - t0)
        return vals, key, npts

    def _handler_class(self):
        emu = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"
            timeout = 120  # a silent client does not hold a thread forever
            server_version = "turbnav-jhtdb-emulator"

            def log_message(self, fmt, *args):  # the default writes the URL (token) to stderr
                emu._emit("[jhtdb-emulator] " + (fmt % args))

            def _send(self, status, payload: bytes, ctype="application/json", headers=None):
                self.send_response(status)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(payload)))
                self.send_header("Connection", "close")
                for k, v in (headers or {}).items():
                    self.send_header(k, v)
                self.end_headers()
                self.wfile.write(payload)
                self.close_connection = True

            def _error(self, status, description, headers=None):
                self._send(
                    status, json.dumps({"description": [description]}).encode(), headers=headers
                )

            def log_request(self, code="-", size="-"):
                pass  # one line per request is written by the handlers below

            def do_GET(self):
                path = urlsplit(self.path).path
                emu._count(requests=1)
                if path == METADATA_PATH:
                    emu._count(metadata_requests=1)
                    with emu._lock:
                        i = emu._metadata_index
                        emu._metadata_index += 1
                    mf = emu.faults.metadata_faults
                    kind = mf[i] if i < len(mf) else None
                    if kind == "503":
                        self._send(503, b"Service Unavailable", "text/plain")
                    elif kind == "drop":
                        self.close_connection = True
                        try:
                            self.connection.shutdown(socket.SHUT_RDWR)
                        except OSError:
                            pass
                    else:
                        self._send(200, emu._metadata)
                    if kind is not None:
                        emu._emit(f"[jhtdb-emulator] GET {self.path} -> fault {kind}")
                        return
                elif path == STATS_PATH:
                    self._send(200, json.dumps(emu.stats(), sort_keys=True).encode())
                else:
                    self._error(404, f"{path} is not served by the emulator")
                emu._emit(f"[jhtdb-emulator] GET {self.path}")

            def do_POST(self):
                t_start = time.perf_counter()
                n = int(self.headers.get("Content-Length") or 0)
                body = self.rfile.read(n).decode("utf-8", "replace") if n else ""
                url = urlsplit(self.path)
                with emu._lock:
                    emu._c["requests"] += 1
                    if url.path != VALUES_PATH:
                        index = None
                    else:
                        index = emu._index
                        emu._index += 1
                        emu._c["data_requests"] += 1
                        emu._c["in_flight"] += 1
                        emu._c["max_in_flight"] = max(emu._c["max_in_flight"], emu._c["in_flight"])
                if index is None:
                    self._error(404, f"{url.path} is not served by the emulator")
                    emu._emit(f"[jhtdb-emulator] POST {self.path} -> 404")
                    return
                status, note, npts = 200, "", 0
                try:
                    status, note, npts = self._values(index, url, body)
                except (ConnectionError, OSError) as e:  # the client went away
                    status, note = 0, f"client gone ({type(e).__name__})"
                finally:
                    with emu._lock:
                        emu._c["in_flight"] -= 1
                    emu._emit(
                        f"[jhtdb-emulator] #{index} POST {self.path} -> {status or '-'} "
                        f"{npts} points{note} {1e3 * (time.perf_counter() - t_start):.1f} ms"
                    )
                    emu._write_stats()

            def _values(self, index, url, body):
                plan = emu.faults
                kind, rng = plan.draw(index)
                delay = plan.latency_ms + plan.jitter_ms * rng.random()
                if delay > 0:
                    emu._stopping.wait(delay / 1e3)
                if emu._bucket is not None:
                    wait = emu._bucket.take()
                    if wait > 0:
                        emu._count(rate_limited=1)
                        after = max(int(plan.retry_after_s), math.ceil(wait))
                        self._error(
                            plan.rate_limit_status,
                            f"rate limit exceeded: retry after {after} s",
                            {"Retry-After": str(after)},
                        )
                        return plan.rate_limit_status, " rate-limited", 0
                query = {k: v[0] for k, v in parse_qs(url.query, keep_blank_values=True).items()}
                try:
                    vals, key, npts = emu._values(query, body)
                except _Reply as r:
                    if r.status != 401:
                        emu._count(bad_requests=1)
                    self._error(r.status, r.description, r.headers)
                    # a rejected token is in the description the client gets, never in the log
                    note = emu._redact(r.description, query.get("authToken", ""))
                    return r.status, f" ({note})", 0
                if kind is not None:
                    with emu._lock:
                        emu._faults[kind] += 1
                if kind in ("503", "500", "429"):
                    code = int(kind)
                    hdr = {"Retry-After": str(int(plan.retry_after_s))} if code != 500 else None
                    self._error(code, f"injected fault {code}", hdr)
                    return code, f" fault {kind}", npts
                if kind == "timeout":
                    emu._stopping.wait(plan.timeout_sleep_s)
                    self.close_connection = True
                    return 0, " fault timeout (no answer)", npts
                if plan.points_per_s is not None:
                    with emu._slots:
                        emu._stopping.wait(npts / plan.points_per_s)
                variant = ""
                if kind == "malformed":
                    variant = plan.malformed[rng.randrange(len(plan.malformed))]
                    payload, ctype = malformed_answer(vals, variant, rng)
                else:
                    payload, ctype = _encode(vals), "application/json"
                if kind == "truncate":
                    cut = payload[: max(1, len(payload) // 2)]
                    self._send(200, cut, ctype)
                    return 200, " fault truncate", npts
                if kind == "drop":
                    self.send_response(200)
                    self.send_header("Content-Type", ctype)
                    self.send_header("Content-Length", str(len(payload)))
                    self.end_headers()
                    self.wfile.write(payload[: len(payload) // 2])
                    self.wfile.flush()
                    try:
                        self.connection.shutdown(socket.SHUT_RDWR)
                    except OSError:
                        pass
                    self.close_connection = True
                    return 200, " fault drop (connection closed mid-answer)", npts
                if kind == "malformed":
                    self._send(200, payload, ctype)
                    return 200, f" fault malformed:{variant}", npts
                # counted before the answer leaves (a client that has it sees it counted) and
                # taken back if it cannot be sent
                with emu._lock:
                    dup = key in emu._answered_keys
                    emu._answered_keys.add(key)
                    emu._c["answered"] += 1
                    emu._c["points_served"] += npts
                    emu._c["duplicate_answers" if dup else "distinct_answers"] += 1
                try:
                    self._send(200, payload, ctype)
                except OSError:
                    with emu._lock:
                        emu._c["answered"] -= 1
                        emu._c["points_served"] -= npts
                        emu._c["duplicate_answers" if dup else "distinct_answers"] -= 1
                        if not dup:
                            emu._answered_keys.discard(key)
                    raise
                emu._log_answer(key, npts, query)
                return 200, "", npts

        return Handler


def _encode(vals: np.ndarray) -> bytes:
    # float32 -> float64 is exact and so is repr's round trip: the client's float32 cast of
    # the parsed numbers gives back these float32 values bit for bit
    return json.dumps(np.asarray(vals, dtype=np.float64).tolist()).encode()
