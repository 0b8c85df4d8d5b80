"""The decisions table: one row per game, the 13 features, the C/D label and context columns.

Written by ``giveway simulate --decisions`` and by the study export; read here by every
learner.  :func:`load_decisions` validates it, :func:`fingerprint` names its content, and
:func:`synthetic_decisions` makes tables with a known rule for tests and benchmarks.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from sim.features import CONTEXT_COLUMNS, FEATURE_NAMES, MOVES

__all__ = [
    "CONTEXT_COLUMNS",
    "FEATURE_NAMES",
    "LABEL",
    "fingerprint",
    "load_decisions",
    "synthetic_decisions",
]

LABEL = "label"
# Context columns read as text; empty cells become "" so grouping never meets NaN.
_TEXT_CONTEXT = ("study", "participant", "run", "scenario", "decided_by")


def _read_table(path: Path) -> pd.DataFrame:
    if not path.exists():
        raise FileNotFoundError(f"no decisions table at {path}")
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        return pd.read_parquet(path)
    if suffix in (".jsonl", ".ndjson"):
        return pd.read_json(path, lines=True, dtype=False)
    text_columns = {name: str for name in (LABEL, *_TEXT_CONTEXT)}
    return pd.read_csv(path, dtype=text_columns, keep_default_na=False, na_values=[""])


def _bad_rows(mask: pd.Series) -> str:
    rows = [str(i) for i in np.flatnonzero(mask.to_numpy())[:5]]
    more = " …" if int(mask.sum()) > 5 else ""
    return ", ".join(rows) + more


def load_decisions(
    source: str | Path | pd.DataFrame,
) -> tuple[pd.DataFrame, NDArray[np.str_], pd.DataFrame]:
    """Read and validate a decisions table.

    Returns ``(X, y, meta)``: ``X`` the 13 features in ``FEATURE_NAMES`` order as float64,
    ``y`` the labels ``"C"``/``"D"``, ``meta`` every ``CONTEXT_COLUMNS`` column (absent ones
    empty).  Raises ``ValueError`` naming missing columns, non-numeric or missing feature
    values, and labels other than C/D (with 0-based row numbers).
    """
    frame = source.copy() if isinstance(source, pd.DataFrame) else _read_table(Path(source))
    frame = frame.reset_index(drop=True)
    missing = [name for name in (*FEATURE_NAMES, LABEL) if name not in frame.columns]
    if missing:
        raise ValueError(f"decisions table is missing columns: {', '.join(missing)}")
    if frame.empty:
        raise ValueError("decisions table has no rows")
    features = {}
    for name in FEATURE_NAMES:
        values = pd.to_numeric(frame[name], errors="coerce").astype(np.float64)
        bad = ~np.isfinite(values)
        if bad.any():
            rows = _bad_rows(bad)
            raise ValueError(f"column {name}: missing or non-numeric values in rows {rows}")
        features[name] = values
    X = pd.DataFrame(features, columns=list(FEATURE_NAMES))
    labels = frame[LABEL].astype("string").str.strip()
    bad_label = ~labels.isin(MOVES).fillna(False).astype(bool)
    if bad_label.any():
        shown = sorted({str(v) for v in labels[bad_label].fillna("<empty>")})[:5]
        raise ValueError(
            f"column label: values must be C or D; got {', '.join(map(repr, shown))} "
            f"in rows {_bad_rows(bad_label)}"
        )
    y = labels.to_numpy(dtype=str)
    meta = pd.DataFrame(index=frame.index)
    for name in CONTEXT_COLUMNS:
        column = frame[name] if name in frame.columns else pd.Series(pd.NA, index=frame.index)
        meta[name] = _as_text(column) if name in _TEXT_CONTEXT else column
    return X, y, meta


def _as_text(column: pd.Series) -> pd.Series:
    """Text ids; whole numbers without ".0" (a frame with gaps holds ints as floats)."""
    if pd.api.types.is_numeric_dtype(column.dtype) and not pd.api.types.is_bool_dtype(column.dtype):
        numbers = pd.to_numeric(column, errors="coerce")
        whole = numbers.notna() & (numbers % 1 == 0)
        text = column.astype("string")
        text[whole] = numbers[whole].astype("int64").astype("string")
        return text.fillna("").str.strip()
    return column.astype("string").fillna("").str.strip()


def fingerprint(X: pd.DataFrame, y: NDArray[np.str_], meta: pd.DataFrame | None = None) -> str:
    """SHA-256 over the canonical rows, in table order.

    A canonical row is the 13 features as Python's shortest round-trip ``repr`` of the
    float, the label, the scenario and the participant, comma-separated, after a header line.
    """
    columns = [*FEATURE_NAMES, LABEL, "scenario", "participant"]
    digest = hashlib.sha256((",".join(columns) + "\n").encode())
    values = X.loc[:, list(FEATURE_NAMES)].to_numpy(dtype=np.float64)
    n = values.shape[0]
    scenario = _context_text(meta, "scenario", n)
    participant = _context_text(meta, "participant", n)
    for row, label, scen, part in zip(values, y, scenario, participant, strict=True):
        cells = [repr(float(v)) for v in row] + [str(label), scen, part]
        digest.update((",".join(cells) + "\n").encode())
    return digest.hexdigest()


def _context_text(meta: pd.DataFrame | None, name: str, n: int) -> list[str]:
    if meta is None or name not in meta.columns:
        return [""] * n
    return [str(v) for v in meta[name].astype("string").fillna("")]


def synthetic_decisions(
    n_rows: int = 300, *, seed: int = 0, flip: float = 0.0, scenarios: str = "abcd"
) -> pd.DataFrame:
    """A decisions table whose label depends only on ``td`` and ``ODC``.

    The robot plays D when its delay ``td`` (uniform 0–10 s) reaches 6 s or the opponent's
    cost of giving way ``ODC`` (uniform 0–12) is at most 4 — the ``threshold`` bot's rule —
    and C otherwise; each label is then flipped with probability ``flip``.  The other 11
    features are independent noise on plausible ranges.
    """
    rng = np.random.default_rng(seed)
    data: dict[str, object] = {}
    for name in FEATURE_NAMES:
        data[name] = rng.uniform(0.0, 12.0, n_rows)
    data["td"] = rng.uniform(0.0, 10.0, n_rows)
    data["Nd"] = rng.integers(0, 15, n_rows).astype(np.float64)
    data["delta_smax"] = rng.uniform(0.0, 40.0, n_rows)
    td = np.asarray(data["td"])
    odc = np.asarray(data["ODC"])
    defect = (td >= 6.0) | (odc <= 4.0)
    defect ^= rng.random(n_rows) < flip
    data[LABEL] = np.where(defect, "D", "C")
    data["study"] = "synthetic"
    data["participant"] = [f"p{i}" for i in rng.integers(1, 7, n_rows)]
    data["run"] = ""
    data["scenario"] = rng.choice(list(scenarios), n_rows)
    data["seed"] = seed
    data["conflict_index"] = np.arange(n_rows) // 4
    data["game_index"] = np.arange(n_rows) % 4
    data["sim_time"] = np.round(np.arange(n_rows) * 1.5, 3)
    data["n_opponents"] = 1
    data["decided_by"] = "threshold"
    data["reaction_time_ms"] = np.nan
    return pd.DataFrame(data)
