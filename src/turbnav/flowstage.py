"""The flow stage as library calls: generate (or adopt) a flow store and its flow card.

Snakemake rules call these; a researcher can call them directly::

    from turbnav.dns import DNSParams
    from turbnav.flowstage import make_dns_flow
    card = make_dns_flow("flow.zarr", DNSParams(n=32, nu=0.03), card_json="card.json")
"""
from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

from . import __version__
from .store import FlowStoreWriter, open_flow_store, read_flow_card, update_store_attrs


def make_dns_flow(store_path, params, card_json=None, spectrum_stem=None, progress=print) -> dict:
    """Run the DNS, write its frames into a new store (atomically), compute the flow card.

    The card is stored as the store attribute ``flow_card`` and, if ``card_json`` is given,
    as a JSON file; ``spectrum_stem`` (path without suffix) gets the spectrum plot as PDF and
    PNG. Returns the card.
    """
    from .dns import TWO_PI, run_dns
    from .flowcard import compute_flow_card

    provenance = {"generator": "turbnav.dns", "turbnav_version": __version__,
                  "params": asdict(params)}
    writer = FlowStoreWriter(store_path, n=params.n, box_size=TWO_PI,
                             viscosity=params.nu, source="dns", provenance=provenance)
    with writer as w:
        meta = run_dns(params, on_frame=lambda i, t, u: w.write_frame(i, t, u), progress=progress)
        provenance["dns"] = {k: v for k, v in meta.items()
                             if not isinstance(v, (list, tuple)) or len(v) < 50}
        if progress:
            progress(f"[flow] computing the flow card from {len(w.times)} frames")
        # The card is computed from the frames just written, before the store is renamed
        # into place, so a complete-looking store always carries its card.
        card = compute_flow_card(w.frames, w.times, w.box_size, params.nu)
        w.set_attrs(provenance=provenance, flow_card=card)
    _save_card(card, card_json, spectrum_stem)
    return card


def card_for_store(store_path, card_json=None, spectrum_stem=None, recompute=False) -> dict:
    """Flow card of an existing store (computed and saved if absent or ``recompute``)."""
    from .flowcard import compute_flow_card

    ds = open_flow_store(store_path)
    if "flow_card" in ds.attrs and not recompute:
        card = read_flow_card(ds)
    else:
        card = compute_flow_card(ds["velocity"], ds["time"].values, ds.attrs["box_size"],
                                 ds.attrs["viscosity"])
        update_store_attrs(store_path, flow_card=card)
    _save_card(card, card_json, spectrum_stem)
    return card


def _save_card(card, card_json, spectrum_stem):
    from .flowcard import plot_spectrum, write_flow_card_json

    if card_json:
        write_flow_card_json(card, card_json)
    if spectrum_stem:
        Path(spectrum_stem).parent.mkdir(parents=True, exist_ok=True)
        plot_spectrum(card, spectrum_stem)

