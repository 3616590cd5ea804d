"""Small tabular outputs (CSV), written atomically."""

from __future__ import annotations

import os
from pathlib import Path


def write_csv_atomic(df, path) -> None:
    """Write a DataFrame as CSV via a temporary file and rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    df.to_csv(tmp, index=False, float_format="%.8g")
    os.replace(tmp, path)
