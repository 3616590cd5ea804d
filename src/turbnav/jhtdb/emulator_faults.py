"""The faults the JHTDB emulator injects (:mod:`turbnav.jhtdb.emulator`, whose docstring
lists them): the plan (:class:`FaultPlan`, deterministic per seed and request index), the
rate limiter (:class:`TokenBucket`) and the wrong-but-parseable answers
(:func:`malformed_answer`)."""

from __future__ import annotations

import json
import random
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from turbnav.jhtdb.emulator_service import MISSING

__all__ = [
    "FAULT_KINDS",
    "MALFORMED_KINDS",
    "METADATA_FAULT_KINDS",
    "SPREAD_KINDS",
    "FaultPlan",
    "TokenBucket",
    "malformed_answer",
]

#: per-request fault kinds, in the order their probabilities are stacked
FAULT_KINDS = ("503", "500", "429", "timeout", "drop", "truncate", "malformed")
MALFORMED_KINDS = ("rows", "placeholder", "html", "nan")
#: the kinds a bare ``--fault-rate P`` spreads P over (no timeout: it holds a thread)
SPREAD_KINDS = ("503", "429", "drop", "truncate", "malformed")
#: kinds of ``FaultPlan.metadata_faults``
METADATA_FAULT_KINDS = ("503", "drop")

# ---------------------------------------------------------------------------------------------
# faults
# ---------------------------------------------------------------------------------------------


@dataclass
class FaultPlan:
    """Faults the emulator injects (all off by default); see the module docstring.

    ``rates``: ``{kind: probability per data request}`` for kinds of :data:`FAULT_KINDS`
    (their sum at most 1); ``schedule``: ``{data request index: kind}`` (0-based, in order of
    arrival; overrides ``rates`` there). The draw for request ``i`` uses a generator seeded
    with ``(seed, i)``, so a run with the same request order gets the same faults.
    ``latency_ms`` + uniform ``[0, jitter_ms)`` before every data request is handled.
    ``rate_limit_rps``: a token bucket of that many data requests per second (``burst``
    tokens deep, default ``max(1, rate)``); a request finding it empty is answered
    ``rate_limit_status`` (429 or 503) with ``Retry-After`` (whole seconds, at least
    ``retry_after_s``). ``timeout_sleep_s``: how long a ``timeout`` fault holds the request
    before closing (longer than the client's timeout). ``malformed``: the variants a
    ``malformed`` fault picks from (:data:`MALFORMED_KINDS`). ``points_per_s``: the service's
    throughput per slot (a request of N points is held N / points_per_s seconds in one of
    ``slots`` slots; None: as fast as the store answers). ``metadata_faults``: kinds of
    :data:`METADATA_FAULT_KINDS` answering the first metadata requests in turn (``503``: a
    plain-text error page, ``drop``: the connection closed without an answer).
    """

    seed: int = 0
    latency_ms: float = 0.0
    jitter_ms: float = 0.0
    rates: dict = field(default_factory=dict)
    schedule: dict = field(default_factory=dict)
    rate_limit_rps: float | None = None
    burst: float | None = None
    rate_limit_status: int = 429
    retry_after_s: int = 1
    timeout_sleep_s: float = 30.0
    malformed: tuple = ("rows", "placeholder", "html")
    points_per_s: float | None = None
    slots: int = 1
    metadata_faults: tuple = ()

    def __post_init__(self):
        self.metadata_faults = tuple(str(k) for k in self.metadata_faults)
        if set(self.metadata_faults) - set(METADATA_FAULT_KINDS):
            raise ValueError(f"metadata faults must be among {METADATA_FAULT_KINDS}")
        self.rates = {str(k): float(v) for k, v in (self.rates or {}).items()}
        self.schedule = {int(k): str(v) for k, v in (self.schedule or {}).items()}
        self.malformed = tuple(self.malformed)
        bad = sorted(set(self.rates) - set(FAULT_KINDS)) + sorted(
            set(self.schedule.values()) - set(FAULT_KINDS)
        )
        if bad:
            raise ValueError(f"unknown fault kind(s) {bad}; known: {', '.join(FAULT_KINDS)}")
        if any(v < 0 for v in self.rates.values()) or sum(self.rates.values()) > 1.0 + 1e-12:
            raise ValueError(f"fault rates must be >= 0 with a sum <= 1, got {self.rates}")
        if not self.malformed or set(self.malformed) - set(MALFORMED_KINDS):
            raise ValueError(f"malformed variants must be among {MALFORMED_KINDS}")
        if self.rate_limit_status not in (429, 503):
            raise ValueError("rate_limit_status must be 429 or 503")
        if self.rate_limit_rps is not None and not self.rate_limit_rps > 0:
            raise ValueError("rate_limit_rps must be > 0 (None: no limit)")
        if self.points_per_s is not None and not self.points_per_s > 0:
            raise ValueError("points_per_s must be > 0 (None: no limit)")
        if int(self.slots) < 1 or self.latency_ms < 0 or self.jitter_ms < 0:
            raise ValueError("slots must be >= 1 and latency_ms, jitter_ms >= 0")

    def draw(self, index: int) -> tuple[str | None, random.Random]:
        """``(fault kind or None, generator)`` of data request ``index``."""
        rng = random.Random(f"turbnav-emulator:{self.seed}:{index}")
        u = rng.random()  # drawn always, so the generator's later draws do not depend on rates
        if index in self.schedule:
            return self.schedule[index], rng
        acc = 0.0
        for kind in FAULT_KINDS:
            acc += self.rates.get(kind, 0.0)
            if u < acc:
                return kind, rng
        return None, rng


class TokenBucket:
    """Requests per second with a burst (thread-safe)."""

    def __init__(self, rate: float, burst: float):
        self.rate, self.cap = float(rate), float(burst)
        self.tokens = self.cap
        self.t = time.monotonic()
        self.lock = threading.Lock()

    def take(self) -> float:
        """0 if a token was taken, else the seconds until one is available."""
        with self.lock:
            now = time.monotonic()
            self.tokens = min(self.cap, self.tokens + (now - self.t) * self.rate)
            self.t = now
            if self.tokens >= 1.0:
                self.tokens -= 1.0
                return 0.0
            return (1.0 - self.tokens) / self.rate


def malformed_answer(vals: np.ndarray, variant: str, rng: random.Random) -> tuple[bytes, str]:
    """A complete, parseable answer that is wrong in the way ``variant`` says."""
    if variant == "html":
        page = "<html><body><h1>502 Bad Gateway</h1></body></html>"
        return page.encode(), "text/html"
    bad = np.asarray(vals, dtype=np.float64).copy()
    if variant == "rows":
        bad = bad[:-1]
    elif variant == "placeholder":
        bad.flat[rng.randrange(bad.size)] = MISSING
    elif variant == "nan":
        bad.flat[rng.randrange(bad.size)] = float("nan")
    return json.dumps(bad.tolist()).encode(), "application/json"
