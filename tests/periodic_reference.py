"""Independent references of the periodic target search for the tests: every image of
a separation within a few boxes, and a sorted list of all distances."""

import numpy as np


def brute_separation(s, t, L, image_dz):
    """All images within two boxes; the minimum-image one per component, then the rule."""
    d = np.asarray(t, float) - np.asarray(s, float)
    best = np.empty(3)
    for c in range(3):
        # every image within a few boxes of the nearest integer number of boxes
        cands = d[c] + L * (np.arange(-3, 4) - np.round(d[c] / L))
        best[c] = cands[np.argmin(np.abs(cands))]
    if best[2] > image_dz:
        best[2] -= L
    return best


def brute_nearest(s, targets, L, image_dz, K):
    d2 = []
    for m in range(targets.shape[1]):
        r = brute_separation(s, targets[:, m], L, image_dz)
        d2.append((float(r @ r), m))
    d2.sort()
    return [m for _, m in d2[:K]], [q for q, _ in d2[:K]]
