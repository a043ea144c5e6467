"""The layout candidates of `place`: where actuators and sensors may go and how many a layout has."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from plants.beam import InputError

# Default PBH threshold: a layout whose weakest controlled-mode participation (|phi_k(x)| over
# the mode's peak along the beam) is below 1 % leans on a position near a node: on the paper's
# beam that is within ~1 mm (0.1 % of L) of a node of mode 4, so a mounting error of that size
# loses the mode, and the gains that damp it grow as 1 / participation. The report states the
# distance for the beam at hand (node_distance).
MIN_PBH_MARGIN = 0.01
# Layouts designed in one run: each is a design and a closed loop (~10 ms), so 20,000 is minutes on a
# few cores (every node, 2 actuators x 2 sensors: 6,084); the 511,225 of 4 x 4 would be hours.
MAX_LAYOUTS = 20_000


@dataclass(frozen=True)
class Candidates:
    """Candidate positions [m] of the actuators and sensors and how many of each a layout has."""

    actuator_x: tuple[float, ...]
    sensor_x: tuple[float, ...]
    actuators: int = 1
    sensors: int = 1

    def __post_init__(self) -> None:
        for role in ("actuator", "sensor"):
            positions, count = getattr(self, f"{role}_x"), getattr(self, f"{role}s")
            if not positions:
                raise InputError(f"no {role} candidates: give at least one {role} position or node")
            if not (isinstance(count, (int, np.integer)) and count >= 1):
                raise InputError(f"{role} count must be an integer >= 1, got {count!r}")
            if count > len(positions):
                raise InputError(f"{count} {role}s asked for, but only {len(positions)} {role} candidate(s) given")
            seen = set()
            for x in positions:
                if not math.isfinite(x):
                    raise InputError(f"{role} candidate x = {x!r} m is not a finite number")
                if x in seen:
                    raise InputError(f"{role} candidate x = {x:g} m is given twice")
                seen.add(x)

        count = math.comb(len(self.actuator_x), self.actuators) * math.comb(len(self.sensor_x), self.sensors)
        if count > MAX_LAYOUTS:
            raise InputError(f"{count} candidate layouts (C({len(self.actuator_x)}, {self.actuators}) x "
                             f"C({len(self.sensor_x)}, {self.sensors})); at most {MAX_LAYOUTS} are designed in one run: "
                             "give fewer candidate nodes or positions, or fewer actuators or sensors per layout")

    def layouts(self) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
        """Every (actuator indices, sensor indices): combinations, each set once, in a fixed order."""
        acts = itertools.combinations(range(len(self.actuator_x)), self.actuators)
        sens = list(itertools.combinations(range(len(self.sensor_x)), self.sensors))
        return [(a, s) for a in acts for s in sens]
