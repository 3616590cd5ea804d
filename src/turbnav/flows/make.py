"""The flow stage as library calls: generate (or adopt) a flow store and its flow card.

The card of an existing store is :func:`turbnav.flows.store_card.card_for_store`.
Snakemake rules call these; a researcher can call them directly::

    from turbnav.flows.dns import DNSParams
    from turbnav.flows.make import make_dns_flow
    card = make_dns_flow("flow.zarr", DNSParams(n=32, nu=0.03), card_json="card.json")

Every frame that enters a card is checked on read (finite, and equal to the checksum
recorded when it was written; :class:`turbnav.flows.store.VerifiedFrames`). A user's store is only
read: its card goes to ``card_json``, never into the store.
"""

from __future__ import annotations

from dataclasses import asdict


from turbnav import __version__
from turbnav.flows.store import FlowStoreWriter, VerifiedFrames
from turbnav.flows.store_card import save_card


def make_dns_flow(store_path, params, card_json=None, spectrum_stem=None, progress=print) -> dict:
    """Run the DNS, write its frames into a new store (atomically), compute the flow card.

    The card is stored as the store attribute ``flow_card`` and, if ``card_json`` is given,
    as a JSON file; ``spectrum_stem`` (path without suffix) gets the spectrum plot as PDF and
    PNG. The card records ``spinup_converged`` of the DNS. Returns the card.
    """
    from turbnav.flows.card import compute_flow_card
    from turbnav.flows.dns import run_dns

    def card_of(frames, times, box_size, meta):
        card = compute_flow_card(frames, times, box_size, params.nu, k_force=params.k_force)
        card["spinup_converged"] = bool(meta.get("spinup_converged", True))
        return card

    return write_generated_flow(
        store_path,
        params,
        source="dns",
        generator="turbnav.dns",
        run=run_dns,
        card_of=card_of,
        provenance_of=lambda meta: {
            k: v for k, v in meta.items() if not isinstance(v, (list, tuple)) or len(v) < 50
        },
        card_json=card_json,
        spectrum_stem=spectrum_stem,
        progress=progress,
    )


def write_generated_flow(
    store_path,
    params,
    *,
    source,
    generator,
    run,
    card_of,
    provenance_of=lambda meta: meta,
    n_frames=None,
    card_json=None,
    spectrum_stem=None,
    progress=print,
) -> dict:
    """The frame of a flow that turbnav generates (the DNS, the single-scale flow): its
    frames into a new store (atomically), the flow card from them, both saved.

    ``params``: a dataclass with ``n`` and ``nu`` (its fields go into the provenance);
    ``run(params, on_frame=, progress=)`` generates the frames and returns its metadata,
    recorded under ``provenance[source]`` as ``provenance_of(meta)``; ``card_of(frames,
    times, box_size, meta)`` computes the card. Returns the card."""
    from turbnav.flows.dns import TWO_PI

    provenance = {
        "generator": generator,
        "turbnav_version": __version__,
        "params": asdict(params),
    }
    writer = FlowStoreWriter(
        store_path,
        n=params.n,
        box_size=TWO_PI,
        viscosity=params.nu,
        source=source,
        provenance=provenance,
        n_frames=n_frames,
    )
    with writer as w:
        meta = run(params, on_frame=lambda i, t, u: w.write_frame(i, t, u), progress=progress)
        provenance[source] = provenance_of(meta)
        if progress:
            progress(f"[flow] computing the flow card from {len(w.times)} frames")
        # The card is computed from the frames just written, before the store is renamed
        # into place, so a complete-looking store always carries its card; reading them back
        # through the checksum check proves the bytes on disk are the ones computed.
        frames = VerifiedFrames(
            w._tmp, times=w.times, crcs=[w._crc[i] for i in range(len(w.times))]
        )
        card = card_of(frames, w.times, w.box_size, meta)
        card["integrity"] = {"frames_verified": frames.checked, "checksums": True}
        w.set_attrs(provenance=provenance, flow_card=card)
    save_card(card, card_json, spectrum_stem)
    return card
