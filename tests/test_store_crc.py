"""The flow store's checksums reject a single flipped bit, through the checks the workflow
runs (the swimmer jobs' once-per-process store check and the flow card of a store).

Independent of ``tests/test_integrity.py``'s checksum test (a value changed by 0.25, caught
by ``verify_flow_store``): here the smallest possible corruption, one flipped low mantissa
bit that leaves every value finite and within 1e-7 of the original, in the chunk file of
one frame; the CRC-32 is recomputed here with ``zlib`` from the chunk file's bytes (the
store's chunks are uncompressed float32 little-endian frames) and must be the one the error
reports, beside the one recorded at write time.
"""

import zlib
from pathlib import Path

import numpy as np
import pytest

from turbnav.core.errors import FlowStoreError
from turbnav.flows.store import FlowStoreWriter, open_flow_store
from turbnav.flows.store_card import card_for_store
from turbnav.pipeline.jobs import verified_store

N, NT, DT = 8, 5, 0.25
L = 2 * np.pi


def write_store(path):
    """A small store of smooth finite frames (a few low Fourier modes, changing in time)."""
    g = np.arange(N) * (L / N)
    Z, Y, X = np.meshgrid(g, g, g, indexing="ij")
    with FlowStoreWriter(
        path, n=N, box_size=L, viscosity=0.05, source="test", provenance={"test": True}
    ) as w:
        for i in range(NT):
            s = 0.3 * i * DT
            f = np.stack([np.sin(Y + s), np.sin(Z - s) + 0.5 * np.cos(X), np.cos(X + s)])
            w.write_frame(i, 1.0 + i * DT, f.astype(np.float32))


def chunk_file(store, j):
    return Path(store) / "velocity" / "c" / str(j) / "0" / "0" / "0" / "0"


def flip_low_bit(path, index):
    """Flip the lowest mantissa bit of float32 number ``index`` of a raw chunk file."""
    with open(path, "r+b") as fh:
        fh.seek(4 * index)  # little endian: the first byte holds the lowest bits
        b = fh.read(1)[0]
        fh.seek(4 * index)
        fh.write(bytes([b ^ 1]))


def test_one_flipped_bit_in_a_chunk_is_rejected_naming_the_frame(tmp_path):
    store = tmp_path / "flow.zarr"
    write_store(store)
    recorded = [int(c) for c in open_flow_store(store).attrs["frame_crc32"]]
    f = chunk_file(store, 3)
    raw = f.read_bytes()
    assert len(raw) == 4 * 3 * N**3  # one uncompressed float32 frame per chunk file
    # the recorded checksums are those of the chunk files' bytes
    assert recorded == [zlib.crc32(chunk_file(store, j).read_bytes()) for j in range(NT)]
    # intact, the store passes the flow card's check of every frame (verified_store is
    # called only after the flip: its cache is keyed on the files' mtimes, which a flip
    # within the same clock tick as the write would not change)
    assert card_for_store(store, progress=None)["integrity"]["frames_verified"] == NT

    flip_low_bit(f, 1000)
    after = np.frombuffer(f.read_bytes(), dtype="<f4")
    before = np.frombuffer(raw, dtype="<f4")
    changed = np.flatnonzero(after != before)
    assert changed.tolist() == [1000] and np.all(np.isfinite(after))
    assert abs(after[1000] - before[1000]) <= 1.2e-7 * max(abs(before[1000]), 1e-30)
    crc_now = zlib.crc32(f.read_bytes())
    assert crc_now != recorded[3]

    # the swimmer jobs' store check
    with pytest.raises(FlowStoreError) as e:
        verified_store(store)
    msg = str(e.value)
    assert "frame 3" in msg and "checksum" in msg and str(store) in msg
    assert f"{crc_now:#010x}" in msg and f"{recorded[3]:#010x}" in msg
    for j in (0, 1, 2, 4):
        assert f"frame {j}" not in msg
    # the flow card of the store stops too, and writes no card
    card = tmp_path / "card.json"
    with pytest.raises(FlowStoreError, match="frame 3 .*checksum"):
        card_for_store(store, card_json=card, progress=None)
    assert not card.exists()

    # flipped back, the store is accepted again
    flip_low_bit(f, 1000)
    assert f.read_bytes() == raw
    assert verified_store(store)["frames"] == NT
