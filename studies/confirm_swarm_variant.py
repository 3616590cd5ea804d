"""Confirm a swarm variant's gain over the baseline on fresh replicates.

    python studies/confirm_swarm_variant.py no_down --v-s 4 --p-target 0.25 --tp 0.5 \
        --replicates 3-12 [--configs config/studies/swarm_remedies.yaml] [--flow dns64]

A sweep over many variants and configurations (``config/studies/swarm_remedies.yaml``)
picks its best configuration after looking at the replicates it ran, so that
configuration's paired difference to the baseline is biased upward (multiple
comparisons). This runs the chosen variant and the baseline (the swarm at p_target 1) from
replicates the sweep never ran, on the workflow's flow store and optimum table, and prints
each replicate's pair and the mean paired difference with its SE over these replicates.
Printed, not asserted.
"""

import argparse
import json

import numpy as np
import yaml

from turbnav.core.units import Speed
from turbnav.flows.storeflow import StoreFlow
from turbnav.io.tables import read_table
from turbnav.pipeline.config import swarm_variant_params
from turbnav.swim.swarm_runs import SwarmRunSpec, run_swarm


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("variant")
    ap.add_argument("--v-s", default="4", help="speed token (u_rms, or e.g. 1ueta)")
    ap.add_argument("--p-target", type=float, required=True)
    ap.add_argument("--tp", type=float, default=1.0, help="T_p in T_E")
    ap.add_argument("--replicates", default="3-12", help="first-last, inclusive")
    ap.add_argument("--configs", nargs="*", default=["config/studies/swarm_remedies.yaml"])
    ap.add_argument("--flow", default="dns64")
    a = ap.parse_args()
    with open("config/config.yaml") as fh:
        cfg = yaml.safe_load(fh)
    for path in a.configs:
        with open(path) as fh:
            over = yaml.safe_load(fh)
        for k, v in over.items():
            cfg[k] = {**cfg.get(k, {}), **v} if isinstance(v, dict) else v
    params = swarm_variant_params(cfg)
    d = f"results/flow/{a.flow}"
    with open(f"{d}/flow_card.json") as fh:
        card = json.load(fh)
    flow = StoreFlow(f"{d}/store.zarr")
    optimum = read_table(f"results/local/{a.flow}/vs{a.v_s}/optimum.csv")
    sw = cfg["swimmers"]
    v_s = Speed.from_token(a.v_s).in_u_rms(card)
    first, last = (int(x) for x in a.replicates.split("-"))

    def chi(variant, p, r):
        spec = SwarmRunSpec(
            v_s=v_s,
            speed=a.v_s,
            p_target=p,
            T_p_T_E=a.tp,
            variant=variant,
            variant_params=params[variant],
            j_stay=cfg["swarm"]["j_stay"],
            n_swimmers=int(sw["n_swimmers"]),
            seed=int(sw["seed"]),
            dt_ctrl_tau_eta=float(sw["dt_ctrl_tau_eta"]),
            substeps=int(sw["substeps"]),
            sampling=sw["sampling"],
            replicate=r,
        )
        ds = run_swarm(flow, card, spec, optimum, threads=1, progress=False)
        return float(ds["chi_z"].values.astype(np.float64).mean())

    diffs = []
    for r in range(first, last + 1):
        v, b = chi(a.variant, a.p_target, r), chi(cfg["swarm"]["variant"], 1.0, r)
        diffs.append(v - b)
        print(
            f"replicate {r}: {a.variant} {v:.4f}, baseline {b:.4f}, diff {v - b:+.4f}", flush=True
        )
    x = np.array(diffs)
    print(
        f"{a.variant} at v_s {a.v_s}, p_target {a.p_target:g}, T_p {a.tp:g} T_E: "
        f"<chi_z> - baseline = {x.mean():+.4f} +- {x.std(ddof=1) / np.sqrt(x.size):.4f} "
        f"(SE over {x.size} fresh replicates; {np.mean(x > 0):.0%} above)"
    )


if __name__ == "__main__":
    main()
