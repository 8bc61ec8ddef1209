"""The words the robustness suite's documents use (docs/ROBUSTNESS.md, summary.md, its
figures): design values in plain words and the interval's name. A module of its own so
that robust_doc and viz/plots_robust import it, not each other."""
from __future__ import annotations

from .statistics import INTERVAL_WORDS

#: design values with a plain-words name
WORDS = {"none": "without estimate", "continuous": "with estimate",
         "events": "estimate at events", "False": "force estimate only",
         "True": "force and flux estimates"}


def name(value) -> str:
    """A design value in plain words (its text where it has none)."""
    return WORDS.get(value, str(value))


def ci(plant_summary: dict) -> str:
    """The interval a plant's summary states its P(fail) with, e.g. "95 % Wilson"."""
    return f"95 % {INTERVAL_WORDS.get(plant_summary.get('interval', 'wilson'), 'Wilson')}"
