"""The mismatch parameters: what each moves in the plant, its search range and its normalised unit.

The design stays nominal; a parameter moves the plant only (a Scenario field). Per-parameter
margins are searched within SEARCH (a physical range around the nominal); the worst combination is
sought in normalised units, u = -1 at the low end and u = +1 at the high end of each parameter's
range (the study's [robustness] table, else DEFAULT_RANGES): a box of size s holds every
combination with |u_i| <= s, so a worst-case size above 1 means no combination within the stated
ranges destabilises the loop (as MATLAB's robstab margin > 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from harness.model.scenario import MAX_DELAY_PERIODS, Scenario
from harness.model.tables import check_names
from plants.beam import InputError


@dataclass(frozen=True)
class Parameter:
    name: str
    unit: str  # "" for a ratio
    log: bool  # searched and normalised on a log scale (factors and gains)
    text: str
    plant: bool  # moves the plant's model (a rebuild), else only the loop (gains, delay)

    def nominal(self, scenario: Scenario) -> float:
        return float(getattr(scenario, self.name))

    def coordinate(self, value: float) -> float:
        return math.log(value) if self.log else value

    def value(self, coordinate: float) -> float:
        return math.exp(coordinate) if self.log else coordinate


PARAMETERS = {p.name: p for p in (
    Parameter("ei_factor", "", True, "plant EI (and EA) / design EI", True),
    Parameter("rho_a_factor", "", True, "plant rho A / design rho A", True),
    Parameter("spin_error", "", False, "plant spin / design spin - 1", True),
    Parameter("actuator_gain", "", True, "force applied / force commanded", False),
    Parameter("sensor_gain", "", True, "deflection reported / deflection", False),
    Parameter("delay", "s", False, "unmodelled input delay (any fraction of a period)", False),
    Parameter("actuator_offset", "m", False, "plant actuator position - design position", True),
    Parameter("sensor_offset", "m", False, "plant sensor position - design position", True),
    Parameter("damping", "", False, "plant material damping ratio", True),
)}
PLANT_PARAMETERS = tuple(name for name, p in PARAMETERS.items() if p.plant)
LOOP_GAINS = ("actuator_gain", "sensor_gain")  # the loop's spectrum depends on their product only
SEARCH_FACTOR = 10.0  # EI and rho A factors searched in [nominal / 10, nominal * 10]
SEARCH_GAIN = 1e3  # gains searched over +-60 dB
SEARCH_DELAY_PERIODS = MAX_DELAY_PERIODS  # delays searched up to 100 control periods
SEARCH_SPIN = (-0.99, 1.0)  # spin error (the beam's strain limit may end it earlier)
SEARCH_DAMPING = 0.9
OFFSET_RANGE = 0.01  # of the beam length: the default normalised range of a position error


def positions(scenario: Scenario, name: str) -> tuple[float, ...]:
    layout = scenario.layout()
    return layout.actuator_x if name == "actuator_offset" else layout.sensor_x


def search_range(scenario: Scenario, name: str) -> tuple[float, float]:
    """(low, high) within which the parameter's stability limits are sought (a fixed range is
    widened to hold a nominal past it: a damping ratio of 0.95 is searched up to 0.95, i.e. not above)."""
    low, high = _search_range(scenario, name)
    nominal = PARAMETERS[name].nominal(scenario)
    return min(low, nominal), max(high, nominal)


def _search_range(scenario: Scenario, name: str) -> tuple[float, float]:
    nominal = PARAMETERS[name].nominal(scenario)
    if name in ("ei_factor", "rho_a_factor"):
        return nominal / SEARCH_FACTOR, nominal * SEARCH_FACTOR
    if name in ("actuator_gain", "sensor_gain"):
        return nominal / SEARCH_GAIN, nominal * SEARCH_GAIN
    if name == "spin_error":
        return SEARCH_SPIN
    if name == "delay":
        return 0.0, SEARCH_DELAY_PERIODS * scenario.control_period
    if name == "damping":
        return 0.0, SEARCH_DAMPING
    xs = positions(scenario, name)  # every actuator (sensor) moves together and stays on the beam
    return nominal - min(xs), nominal + scenario.layout().length - max(xs)


def default_range(scenario: Scenario, name: str) -> tuple[float, float]:
    """The normalised unit of each parameter when the study gives none (DEFAULT_RANGES' rules)."""
    nominal = PARAMETERS[name].nominal(scenario)
    rule = DEFAULT_RANGES[name]
    if name in ("actuator_offset", "sensor_offset"):
        low, high = search_range(scenario, name)
        span = OFFSET_RANGE * scenario.layout().length
        return max(low, nominal - span), min(high, nominal + span)
    if name == "delay":
        return nominal, nominal + scenario.control_period
    if PARAMETERS[name].log:
        return nominal / rule, nominal * rule
    if name == "damping":
        return nominal * (1 - rule), nominal * (1 + rule)
    return nominal - rule, nominal + rule


# What a test bench gets wrong, as the unit of each parameter (stated in the README):
DEFAULT_RANGES = {
    "ei_factor": 1.1,  # EI within a factor 1.1 (10 %)
    "rho_a_factor": 1.05,  # rho A within 5 %
    "spin_error": 0.02,  # spin within 2 %
    "actuator_gain": 1.25,  # +-1.9 dB
    "sensor_gain": 1.25,
    "delay": 1.0,  # one control period (the rule lives in default_range)
    "actuator_offset": OFFSET_RANGE,  # 1 % of the length
    "sensor_offset": OFFSET_RANGE,
    "damping": 0.5,  # the damping ratio within 50 %
}


def unit_ranges(scenario: Scenario, given: dict[str, tuple[float, float]] | None = None) -> dict[str, tuple[float, float]]:
    """Every parameter's (low, high), the given ones checked: low <= nominal <= high, low < high,
    inside the search range."""
    ranges = {name: default_range(scenario, name) for name in PARAMETERS}
    for name, pair in (given or {}).items():
        check_names("[robustness]", [name], PARAMETERS)
        low, high = (float(v) for v in pair)
        nominal = PARAMETERS[name].nominal(scenario)
        search = search_range(scenario, name)
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise InputError(f"[robustness] {name} = [{low:g}, {high:g}] is an empty or inverted range; give [low, high] with low < high")
        if not low <= nominal <= high:
            raise InputError(f"[robustness] {name} = [{low:g}, {high:g}] must contain the nominal {nominal:g}")
        if not (search[0] <= low and high <= search[1]):
            raise InputError(f"[robustness] {name} = [{low:g}, {high:g}] must lie within the search range "
                             f"[{search[0]:g}, {search[1]:g}]")
        ranges[name] = (low, high)
    return ranges


def normalised(scenario: Scenario, name: str, value: float, ranges: dict) -> float:
    """The value in units of its range: -1 at the low end, +1 at the high end (log scale for factors)."""
    p = PARAMETERS[name]
    low, high = (p.coordinate(v) for v in ranges[name])
    x, nominal = p.coordinate(value), p.coordinate(p.nominal(scenario))
    side = (high - nominal) if x >= nominal else (nominal - low)
    if side == 0:
        return math.inf if x != nominal else 0.0
    return (x - nominal) / side


def from_normalised(scenario: Scenario, name: str, u: float, ranges: dict) -> float:
    p = PARAMETERS[name]
    low, high = (p.coordinate(v) for v in ranges[name])
    nominal = p.coordinate(p.nominal(scenario))
    return p.value(nominal + u * ((high - nominal) if u >= 0 else (nominal - low)))


def perturbed(scenario: Scenario, values: dict[str, float]) -> Scenario:
    """The scenario with the plant moved (Scenario refuses values out of its ranges, one line)."""
    return replace(scenario, **values)
