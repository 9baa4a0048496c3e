"""Read a saved `.rrd` back as plain numpy arrays (`rerun.chunk.RrdReader`).

`read(path)` gives, per entity path and component column, the `sim_time` of every row (ns)
and the row's values, concatenated over chunks and sorted by time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

TIMELINE = "sim_time"


@dataclass
class Column:
    """One component of one entity: a time per row and the row's values."""

    t_ns: np.ndarray
    rows: list  # one list of values per row

    def scalars(self) -> np.ndarray:
        """Rows of exactly one number each, as a flat float array."""
        return np.asarray([r[0] for r in self.rows], dtype=float)


@dataclass
class Recording:
    """Everything on the `sim_time` timeline of one recording, plus its static data."""

    columns: dict[tuple[str, str], Column] = field(default_factory=dict)
    static: dict[tuple[str, str], list] = field(default_factory=dict)

    def entities(self) -> set[str]:
        return {e for e, _ in self.columns} | {e for e, _ in self.static}

    def get(self, entity: str, component: str) -> Column:
        """The column `component` (e.g. "Scalars:scalars") of `entity` (leading "/" optional)."""
        entity = entity if entity.startswith("/") else "/" + entity
        try:
            return self.columns[(entity, component)]
        except KeyError:
            raise KeyError(f"no {component} on {entity}; have {sorted(self.entities())}") from None

    def scalars(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        """(t_ns, values) of a scalar series."""
        col = self.get(entity, "Scalars:scalars")
        return col.t_ns, col.scalars()


def read(path: str | Path) -> Recording:
    """Loads the first recording of an .rrd file."""
    parts: dict[tuple[str, str], list[tuple[np.ndarray, list]]] = {}
    rec = Recording()
    for chunk in RrdReader(str(path)).stream():
        rb: pa.RecordBatch = chunk.to_record_batch()
        names = [n for n in rb.schema.names if ":" in n and not n.startswith("rerun.")]
        if chunk.is_static or TIMELINE not in rb.schema.names:
            for n in names:
                rec.static[(chunk.entity_path, n)] = rb.column(n).to_pylist()
            continue
        t = rb.column(TIMELINE).cast(pa.int64()).to_numpy(zero_copy_only=False)
        for n in names:
            parts.setdefault((chunk.entity_path, n), []).append((t, rb.column(n).to_pylist()))
    for key, pieces in parts.items():
        t = np.concatenate([p[0] for p in pieces])
        rows = [r for p in pieces for r in p[1]]
        keep = [i for i, r in enumerate(rows) if r is not None]
        t = t[keep]
        rows = [rows[i] for i in keep]
        order = np.argsort(t, kind="stable")
        rec.columns[key] = Column(t[order], [rows[i] for i in order])
    return rec
