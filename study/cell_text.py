"""Text cells of the exports that a spreadsheet would run as a formula are neutralised.

A participant's label or a bot's operator name is free text from outside. Opened in a
spreadsheet, a CSV cell beginning with ``=``, ``+``, ``-`` or ``@`` is a formula (e.g.
``=HYPERLINK(…)``), and a leading tab or carriage return can hide one. Such a value is
written with a ``'`` in front, in every text cell of the CSV, JSON Lines and ARFF exports
(docs/data-dictionary.md, "Text cells"); Parquet keeps the value as stored, as it is read
by programs, not spreadsheets.
"""

from __future__ import annotations

FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
NEUTRALISING_PREFIX = "'"


def neutralised(value: str) -> str:
    """``value``, with ``'`` in front if a spreadsheet would read it as a formula."""
    return NEUTRALISING_PREFIX + value if value.startswith(FORMULA_STARTS) else value
