"""Parameters of the guided and swarm controllers: :class:`GuidedParams` (simulation units,
built from the config's paper units with the flow card) and :data:`KernelParams`, the tuple
that :func:`turbnav.swim.decision.decide` reads.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

from turbnav.swim.modes import (
    ELECT_UBAR,
    ELECTIONS,
    J_PRECALC,
    STAY_REMAINING,
    TRACK_AIM_TARGET,
    TRACK_AIMS,
)
from turbnav.swim.smoothing import smoothing_alpha

__all__ = ["KernelParams", "GuidedParams"]

#: Parameters of :func:`turbnav.swim.decision.decide`, simulation units. ``strategy``:
#: ``modes.GREEDY`` or ``modes.PRED``; ``r_track``: tracking radius; ``image_dz``: the image
#: rule's threshold on R_z; ``aim_margin``: h_max; ``n_candidates``: K; ``alpha``:
#: smoothing weight per control interval; ``T_E``; ``T_end``: the final time of the run
#: (absolute); ``j_kind``, ``T_p``, ``stay``: ranking and J_stay (codes of
#: :mod:`turbnav.swim.modes`); ``baseline_code``, ``baseline_param``: the local strategy of
#: the baseline mode; ``reaim``: 1 to re-aim tracking (and greedy) headings at every
#: integration step, 0 to hold them.
KernelParams = namedtuple(
    "KernelParams",
    [
        "strategy",
        "v_s",
        "box_size",
        "r_track",
        "image_dz",
        "aim_margin",
        "n_candidates",
        "alpha",
        "T_E",
        "T_end",
        "j_kind",
        "T_p",
        "stay",
        "baseline_code",
        "baseline_param",
        "reaim",
        "hyst_margin",
        "hyst_keep",
        "track_aim",
        "elect_kind",
        "elect_horizon",
        "declump_r",
        "j_margin",
        "track_better",
    ],
    defaults=(0.0, 1.0, TRACK_AIM_TARGET, ELECT_UBAR, 0.0, 0.0, 0.0, 0),
)


def _one_of(cfg: dict, stem: str, units: dict, where: str, optional: bool = False):
    """The value of exactly one of ``stem_<unit>`` keys in ``cfg`` converted by ``units``;
    with ``optional``, ``None`` when none is given."""
    found = [(u, cfg[f"{stem}_{u}"]) for u in units if f"{stem}_{u}" in cfg]
    if optional and not found:
        return None
    if len(found) != 1:
        allowed = ", ".join(f"{stem}_{u}" for u in units)
        raise ValueError(
            f"config key {where}: give exactly one of {allowed}"
            f" (got {[f'{stem}_{u}' for u, _ in found] or 'none'})"
        )
    unit, value = found[0]
    value = float(value)
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"config key {where}.{stem}_{unit}: must be finite and >= 0, got {value}")
    return value * units[unit], unit, value


@dataclass(frozen=True)
class GuidedParams:
    """Guided-control parameters in simulation units (see :data:`KernelParams`).

    Build from paper units with :meth:`from_config`, which accepts each length in ``eta``,
    in units of the integral length ``L`` (``..._L``) or of the box (``..._L_box``), and the
    smoothing time in ``tau_eta``, ``T_E`` or ``T_L``; and the swarm remedies' keys
    (docs/readings.md, "Swarm remedies"; each off when absent): ``hysteresis_margin_u_rms``,
    ``hysteresis_keep_ratio``, ``tracking_aim``, ``election`` with
    ``election_horizon_<tau_eta|T_E|T_L>``, ``declump_<eta|L|L_box>``,
    ``intercept_margin_u_rms``, ``track_if_better``.
    """

    r_track: float
    image_dz: float
    aim_margin: float
    smoothing_time: float
    n_candidates: int = 50
    reaim: bool = True
    describe: str = ""
    #: swarm remedies (docs/readings.md, "Swarm remedies"), each off at its default:
    #: a target keeps its role while its score is above the election cut less
    #: ``hysteresis_margin`` (velocity) or within the top ``hysteresis_keep_ratio`` x the
    #: targets' count (the lower of the two cuts)
    hysteresis_margin: float = 0.0
    hysteresis_keep_ratio: float = 1.0
    #: aim of a tracking swimmer, a key of :data:`turbnav.swim.modes.TRACK_AIMS`
    tracking_aim: str = "target"
    #: the election's score, a key of :data:`turbnav.swim.modes.ELECTIONS`, and the
    #: horizon of its prediction (time; 0 for ``ubar``)
    election: str = "ubar"
    election_horizon: float = 0.0
    #: pursuers within this distance of a pursuer of lower index form its clump (0: off)
    declump_radius: float = 0.0
    #: an interception must beat J_stay by this velocity times J_stay's horizon (0: off)
    intercept_margin: float = 0.0
    #: track a target within r_track only if its predicted displacement beats J_stay
    track_if_better: bool = False

    def __post_init__(self):
        if self.tracking_aim not in TRACK_AIMS:
            raise ValueError(
                f"tracking_aim = {self.tracking_aim!r} (allowed: {', '.join(TRACK_AIMS)})"
            )
        if self.election not in ELECTIONS:
            raise ValueError(f"election = {self.election!r} (allowed: {', '.join(ELECTIONS)})")
        for name in ("hysteresis_margin", "election_horizon", "declump_radius", "intercept_margin"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        r = float(self.hysteresis_keep_ratio)
        if not (math.isfinite(r) and r >= 1):
            raise ValueError(f"hysteresis_keep_ratio must be finite and >= 1, got {r}")
        if (self.election == "ubar") != (float(self.election_horizon) == 0.0):
            raise ValueError(
                "election_horizon: > 0 with election 'gradient' or 'trend', 0 with 'ubar' "
                f"(got {self.election!r} and {self.election_horizon})"
            )

    @classmethod
    def from_config(
        cls, variant: dict, card: dict, where: str = "guided.variants"
    ) -> "GuidedParams":
        """From one entry of the config's ``guided.variants`` (paper units) and the flow card
        (``eta``, ``integral_length``, ``box_size``, ``tau_eta``, ``T_E``, ``T_L`` in
        simulation units); ``where`` names the entry in error messages."""
        lengths = {"eta": card["eta"], "L": card["integral_length"], "L_box": card["box_size"]}
        times = {"tau_eta": card["tau_eta"], "T_E": card["T_E"], "T_L": card["T_L"]}
        r_track, u1, v1 = _one_of(variant, "r_track", lengths, where)
        image_dz, u2, v2 = _one_of(variant, "image_dz", lengths, where)
        margin, u3, v3 = _one_of(variant, "aim_margin", lengths, where)
        tau_s, u4, v4 = _one_of(variant, "smoothing", times, where)
        k = int(variant.get("n_candidates", 50))
        if k < 1:
            raise ValueError(f"config key {where}.n_candidates: must be >= 1, got {k}")
        heading = variant.get("heading", "reaim")
        if heading not in ("reaim", "held"):
            raise ValueError(f"config key {where}.heading: {heading!r} (allowed: reaim, held)")
        desc = (
            f"r_track {v1:g} {u1}, image rule {v2:g} {u2}, aim margin {v3:g} {u3}, "
            f"smoothing {v4:g} {u4}, {k} candidates, heading {heading}"
        )
        remedies, extra = _remedies(variant, card, lengths, times, where)
        return cls(
            r_track=r_track,
            image_dz=image_dz,
            aim_margin=margin,
            smoothing_time=tau_s,
            n_candidates=k,
            reaim=heading == "reaim",
            describe=desc + extra,
            **remedies,
        )

    def kernel_params(
        self,
        strategy: int,
        v_s: float,
        box_size: float,
        dt_ctrl: float,
        T_E: float,
        T_end: float,
        baseline_code: int,
        baseline_param: float,
        j_kind: int = J_PRECALC,
        T_p: float = math.inf,
        stay: int = STAY_REMAINING,
    ) -> KernelParams:
        """The :data:`KernelParams` of one run (simulation units; ``T_end`` absolute; the
        codes of :mod:`turbnav.swim.modes` and :mod:`turbnav.swim.headings`); the smoothing
        weight per control interval ``dt_ctrl`` from :attr:`smoothing_time`."""
        return KernelParams(
            strategy=int(strategy),
            v_s=float(v_s),
            box_size=float(box_size),
            r_track=float(self.r_track),
            image_dz=float(self.image_dz),
            aim_margin=float(self.aim_margin),
            n_candidates=int(self.n_candidates),
            alpha=smoothing_alpha(dt_ctrl, self.smoothing_time),
            T_E=float(T_E),
            T_end=float(T_end),
            j_kind=int(j_kind),
            T_p=float(T_p),
            stay=int(stay),
            baseline_code=int(baseline_code),
            baseline_param=float(baseline_param),
            reaim=1 if self.reaim else 0,
            hyst_margin=float(self.hysteresis_margin),
            hyst_keep=float(self.hysteresis_keep_ratio),
            track_aim=TRACK_AIMS[self.tracking_aim],
            elect_kind=ELECTIONS[self.election],
            elect_horizon=float(self.election_horizon),
            declump_r=float(self.declump_radius),
            j_margin=float(self.intercept_margin),
            track_better=1 if self.track_if_better else 0,
        )


def _remedies(variant: dict, card: dict, lengths: dict, times: dict, where: str):
    """The swarm remedies of one ``guided.variants`` entry: ``(GuidedParams keyword
    arguments, text for describe)``; nothing and ``""`` for a variant without them, so that
    the paper's variants keep their description."""
    kw = {}
    text = []
    margin = float(variant.get("hysteresis_margin_u_rms", 0.0))
    ratio = float(variant.get("hysteresis_keep_ratio", 1.0))
    if not (math.isfinite(margin) and margin >= 0):
        raise ValueError(f"config key {where}.hysteresis_margin_u_rms: must be >= 0, got {margin}")
    if not (math.isfinite(ratio) and ratio >= 1):
        raise ValueError(f"config key {where}.hysteresis_keep_ratio: must be >= 1, got {ratio}")
    if margin > 0:
        kw["hysteresis_margin"] = margin * float(card["u_rms"])
        text.append(f"role kept {margin:g} u_rms below the cut")
    if ratio > 1:
        kw["hysteresis_keep_ratio"] = ratio
        text.append(f"role kept within {ratio:g} x the targets' ranks")
    aim = variant.get("tracking_aim", "target")
    if aim not in TRACK_AIMS:
        raise ValueError(
            f"config key {where}.tracking_aim: {aim!r} (allowed: {', '.join(TRACK_AIMS)})"
        )
    if aim != "target":
        kw["tracking_aim"] = aim
        text.append(f"tracking aim {aim}")
    election = variant.get("election", "ubar")
    if election not in ELECTIONS:
        raise ValueError(
            f"config key {where}.election: {election!r} (allowed: {', '.join(ELECTIONS)})"
        )
    horizon = _one_of(variant, "election_horizon", times, where, optional=True)
    if (election == "ubar") != (horizon is None):
        raise ValueError(
            f"config key {where}: election_horizon_<unit> goes with election gradient or "
            f"trend, and only with them (election {election!r})"
        )
    if horizon is not None:
        if not horizon[0] > 0:
            raise ValueError(f"config key {where}.election_horizon_{horizon[1]}: must be > 0")
        kw["election"] = election
        kw["election_horizon"] = horizon[0]
        text.append(f"election by {election} over {horizon[2]:g} {horizon[1]}")
    gain = float(variant.get("intercept_margin_u_rms", 0.0))
    if not (math.isfinite(gain) and gain >= 0):
        raise ValueError(f"config key {where}.intercept_margin_u_rms: must be >= 0, got {gain}")
    if gain > 0:
        kw["intercept_margin"] = gain * float(card["u_rms"])
        text.append(f"interception margin {gain:g} u_rms")
    better = variant.get("track_if_better", False)
    if not isinstance(better, bool):
        raise ValueError(f"config key {where}.track_if_better: true or false, got {better!r}")
    if better:
        kw["track_if_better"] = True
        text.append("tracking only targets that beat J_stay")
    radius = _one_of(variant, "declump", lengths, where, optional=True)
    if radius is not None and radius[0] > 0:
        kw["declump_radius"] = radius[0]
        text.append(f"de-clumping within {radius[2]:g} {radius[1]}")
    return kw, "".join(f", {t}" for t in text)
