"""The placement advisor: every candidate layout evaluated, ranked, the reference layout placed among them."""

from __future__ import annotations

import time
from dataclasses import dataclass

from harness.model.candidates import MIN_PBH_MARGIN, Candidates
from harness.model.scenario import Scenario
from harness.placement.evaluate import Problem, evaluate, evaluate_all
from harness.placement.rank import gains, rank, rank_of


@dataclass
class Placement:
    problem: Problem
    min_pbh: float
    rows: list[dict]  # ranked (see rank.rank)
    reference: dict  # the study's layout (the paper's by default), ranked or not
    reference_rank: int | None
    reference_among_candidates: bool
    evaluated: int
    wall_s: float
    workers: int

    @property
    def best(self) -> dict | None:
        return self.rows[0] if self.rows and self.rows[0]["rank"] == 1 else None

    @property
    def admissible(self) -> int:
        return sum(row["rank"] is not None for row in self.rows)

    def gains(self) -> dict | None:
        """What the best layout gains over the reference (None without a best, or when the
        reference is not a layout of the same count)."""
        return None if self.best is None else gains(self.best, self.reference)


def place(scenario: Scenario, candidates: Candidates, *, min_pbh: float = MIN_PBH_MARGIN, workers: int = 1) -> Placement:
    started = time.perf_counter()
    problem = Problem(scenario, candidates)
    layouts = candidates.layouts()
    rows = evaluate_all(problem, layouts, workers)
    ranked = rank(rows, min_pbh)
    index = problem.index_of(problem.reference_layout)
    among = index in layouts
    if among:
        reference = next(r for r in ranked if (r["actuator_x"], r["sensor_x"]) == (list(problem.reference_layout.actuator_x),
                                                                               list(problem.reference_layout.sensor_x)))
        reference_rank = reference["rank"]
    else:
        reference = rank([evaluate(problem, *index)], min_pbh)[0] | {"rank": None}
        same_count = (len(index[0]), len(index[1])) == (candidates.actuators, candidates.sensors)
        reference_rank = rank_of(ranked, reference, min_pbh) if same_count else None
    return Placement(problem=problem, min_pbh=min_pbh, rows=ranked, reference=reference, reference_rank=reference_rank,
                     reference_among_candidates=among, evaluated=len(layouts), wall_s=time.perf_counter() - started,
                     workers=workers)
