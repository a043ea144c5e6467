"""The run defaults every command and job starts from, each written once."""

from __future__ import annotations

from plants.paper_data import PAPER_DAMPING

DAMPINGS = (0.0, PAPER_DAMPING)  # validate's damping ratios: undamped (spillover laid bare) and the paper's
REFERENCE = "fe"  # the full-order FE plant: every other plant is checked against it
DURATION = 0.5  # s: about 16 periods of mode 1
QUICK_DURATION = 0.1  # s: validate --quick
