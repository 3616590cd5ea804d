"""Codes of the guided and swarm strategies, of their control modes and of the swarm's roles,
and the unit suffixes of their config keys.

The kernels (:mod:`turbnav.swim.decision`, :mod:`turbnav.swim.guidance`,
:mod:`turbnav.swim.swarm`) compile these as constants, the run datasets record them
(``mode``, ``role``) and the study layer reads them back. This module holds data only (no
numba, no kernel imports), so that reading a record does not pull a kernel into a stage's
code digest.
"""

from __future__ import annotations

__all__ = [
    "GREEDY",
    "PRED",
    "GUIDED_NAMES",
    "MODE_TRACK",
    "MODE_INTERCEPT",
    "MODE_BASELINE",
    "MODE_NAMES",
    "J_PRECALC",
    "J_SWARM",
    "STAY_REMAINING",
    "STAY_HORIZON",
    "STAY_READINGS",
    "ROLE_PURSUER",
    "ROLE_TARGET",
    "GUIDED_UNIT_KEYS",
    "OPTIONAL_UNIT_KEYS",
    "TRACK_AIM_TARGET",
    "TRACK_AIM_ABOVE",
    "TRACK_AIM_BASELINE",
    "TRACK_AIMS",
    "ELECT_UBAR",
    "ELECT_GRADIENT",
    "ELECT_TREND",
    "ELECTIONS",
]

#: guided strategy codes: the first two codes that :mod:`turbnav.swim.headings` reserves
#: for strategies it does not compute (``headings.FIRST_GUIDED``; a test pins the match)
GREEDY = 3
PRED = 4
GUIDED_NAMES = {"greedy": GREEDY, "pred": PRED}

#: control modes recorded per swimmer and control time
MODE_TRACK = 0
MODE_INTERCEPT = 1
MODE_BASELINE = 2
MODE_NAMES = {MODE_TRACK: "track", MODE_INTERCEPT: "intercept", MODE_BASELINE: "baseline"}

#: ranking of interception candidates: Eq. 9 (precalculated target paths) or Eq. 11 (swarm)
J_PRECALC = 0
J_SWARM = 1
#: horizon of J_stay: the remaining time T - t (Eq. 9 as written) or the swarm horizon T_p
STAY_REMAINING = 0
STAY_HORIZON = 1
#: readings of "J_stay unchanged" (docs/readings.md): over the swarm horizon T_p, or over
#: the remaining time T - t as Eq. 9 is written
STAY_READINGS = {"horizon": STAY_HORIZON, "remaining": STAY_REMAINING}

#: roles of the swarm's swimmers, recorded per swimmer and control time
ROLE_PURSUER = 0
ROLE_TARGET = 1

#: the swarm remedies of docs/readings.md ("Swarm remedies"). Aim of a tracking swimmer:
#: the target itself (paper), the point ``aim_margin`` above it, or the baseline heading
#: while the target is below the swimmer
TRACK_AIM_TARGET = 0
TRACK_AIM_ABOVE = 1
TRACK_AIM_BASELINE = 2
TRACK_AIMS = {"target": TRACK_AIM_TARGET, "above": TRACK_AIM_ABOVE, "baseline": TRACK_AIM_BASELINE}
#: score of the swarm's election: the smoothed u_z (paper), or u_z predicted over a horizon
#: from the sampled gradient along the swimmer's baseline velocity, or from the smoothed
#: u_z's own trend
ELECT_UBAR = 0
ELECT_GRADIENT = 1
ELECT_TREND = 2
ELECTIONS = {"ubar": ELECT_UBAR, "gradient": ELECT_GRADIENT, "trend": ELECT_TREND}

#: unit suffixes of the guided parameters a variant must give (exactly one unit each:
#: ``r_track_eta`` or ``r_track_L`` ...; :class:`turbnav.swim.guided_params.GuidedParams`)
GUIDED_UNIT_KEYS = {
    "r_track": ("eta", "L", "L_box"),
    "image_dz": ("eta", "L", "L_box"),
    "aim_margin": ("eta", "L", "L_box"),
    "smoothing": ("tau_eta", "T_E", "T_L"),
}
#: unit suffixes of the remedies' parameters a variant may give (at most one unit each)
OPTIONAL_UNIT_KEYS = {
    "election_horizon": ("tau_eta", "T_E", "T_L"),
    "declump": ("eta", "L", "L_box"),
}
