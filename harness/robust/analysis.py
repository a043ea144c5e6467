"""`robust`'s work: nominal verdicts, per-parameter margins, the worst combination and its replay,
on the FE plant and on the simulators, as tasks on a Dask client (or in this process)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from harness.model.defaults import REFERENCE
from harness.model.scenario import Scenario
from harness.robust.bench import Bench, describe_pole, fe_model
from harness.robust.margins import Margin, margins, relative
from harness.robust.parameters import LOOP_GAINS, normalised
from harness.robust.simulators import TrialCache
from harness.robust.worst import (
    MAX_SIZE,
    SAMPLE,
    WorstCase,
    axis_bound,
    direction_scores,
    directions,
    replay_scale,
    sample_points,
    sample_size,
    sample_statement,
    unstable_count,
    worst_case,
)
from plants.paper_data import PAPER_MODES  # bending modes whose frequencies are compared
from plants.registry import PLANTS

REPLAY_EFOLDS = 20  # the replay is scaled until its linear abscissa is this many e-foldings over the run
CHUNKS = 4  # tasks the worst case's direction scores, and each scheme's box sample, are split into
UNSTABLE_NOTE = "unstable at the nominal (nominal_mode grows): no stability interval, no worst case"


def _bench(scenario: Scenario, schemes: tuple[str, ...], cache: str | None) -> Bench:
    plant = scenario.plant
    model = fe_model if PLANTS[plant].linear else TrialCache(None if cache is None else Path(cache))
    return Bench(scenario, schemes, model)


def nominal_task(scenario: Scenario, schemes: tuple[str, ...], cache: str | None) -> dict:
    with threadpool_limits(limits=1, user_api="blas"):
        bench = _bench(scenario, schemes, cache)
        return {s: {"abscissa": p.abscissa, "stable": p.stable, "mode": describe_pole(scenario, p.pole)}
                for s, p in bench.evaluate({}).items()}


def margins_task(scenario: Scenario, schemes: tuple[str, ...], parameters: tuple[str, ...], cache: str | None) -> dict:
    """parameter -> scheme -> Margin; ``parameters`` share one bench (the loop gains: their scans
    are the same loops)."""
    with threadpool_limits(limits=1, user_api="blas"):
        found = margins(_bench(scenario, schemes, cache), parameters)
        return {p: {s: m[p] for s, m in found.items()} for p in parameters}


def scores_task(scenario: Scenario, schemes: tuple[str, ...], names: tuple[str, ...], ranges: dict, level: float,
                chosen: list[int]) -> dict:
    with threadpool_limits(limits=1, user_api="blas"):
        return direction_scores(_bench(scenario, schemes, None), names, ranges, level, chosen)


def worst_task(scenario: Scenario, scheme: str, names: tuple[str, ...], ranges: dict, axis: dict,
               scores: tuple[float, np.ndarray]) -> WorstCase:
    """The scheme's search, its box sample left to sample_task."""
    with threadpool_limits(limits=1, user_api="blas"):
        return worst_case(_bench(scenario, (scheme,), None), scheme, names, ranges, axis, scores, sample=False)


def sample_task(scenario: Scenario, scheme: str, names: tuple[str, ...], ranges: dict, size: float, rows: list[int]) -> int:
    """How many of the box sample's points ``rows`` are unstable."""
    with threadpool_limits(limits=1, user_api="blas"):
        return unstable_count(_bench(scenario, (scheme,), None), scheme, names, ranges, sample_points(size, len(names))[rows])


def worst_cases(scenario: Scenario, schemes: list[str], names: tuple[str, ...], ranges: dict, axis: dict,
                runner: Runner, replay_plants: tuple[str, ...] = ()) -> tuple[list[WorstCase], dict]:
    """The directions' scores at one level (the largest scheme's bound: each plant shared by every
    scheme, in CHUNKS tasks), then each scheme's search from them; as each search ends, its box
    sample (CHUNKS tasks) and, on ``replay_plants``, its replay are queued, so that they fill the
    cores beside the searches still running. (cases, scheme -> replay)."""
    probe = _bench(scenario, tuple(schemes), None)
    level = max(min(axis_bound(probe, names, ranges, axis[s])[0], MAX_SIZE) for s in schemes) * (1 - 1e-9)
    count = len(directions(len(names)))
    chunks = [list(range(count))[i::CHUNKS] for i in range(CHUNKS)]
    parts = runner.map([(scores_task, scenario, tuple(schemes), names, ranges, level, chunk) for chunk in chunks])
    scores = {}
    for s in schemes:
        values = np.empty(count)
        for chunk, part in zip(chunks, parts):
            values[chunk] = part[s]
        scores[s] = (level, values)
    searches = runner.submit([(worst_task, scenario, s, names, ranges, axis[s], scores[s]) for s in schemes])
    rows = [list(range(SAMPLE))[i::CHUNKS] for i in range(CHUNKS)]
    cases, samples, scales = [], [], {}
    for s, search in zip(schemes, searches):
        case = runner.gather([search])[0]
        cases.append(case)
        samples.append(runner.submit([(sample_task, scenario, s, names, ranges, sample_size(case), part) for part in rows]))
        if replay_plants and case.size is not None:
            scales[s] = runner.submit([(replay_scale_task, scenario, s, names, ranges, case)])
    replays = {}
    for s, task in scales.items():  # each plant's replay a task of its own: the simulators' runs are the longest
        replays[s] = runner.gather(task)[0]
        replays[s]["runs"] = runner.submit([(replay_task, scenario, s, replays[s]["combination"], p) for p in replay_plants])
    for case, sample in zip(cases, samples):
        case.sample = sample_statement(sample_size(case), sum(runner.gather(sample)))
    for replay in replays.values():
        replay["runs"] = dict(zip(replay_plants, runner.gather(replay["runs"])))
    return cases, replays


def replay_scale_task(scenario: Scenario, scheme: str, names: tuple[str, ...], ranges: dict, worst: WorstCase) -> dict:
    """The replay of the worst combination, without its runs: the combination scaled along its ray
    until its growth shows within the run (REPLAY_EFOLDS)."""
    with threadpool_limits(limits=1, user_api="blas"):
        s = replace(scenario, scheme=scheme)
        growth = REPLAY_EFOLDS / s.duration
        size, combination, abscissa = replay_scale(_bench(s, (scheme,), None), scheme, worst, names, ranges, growth)
        return {"size": size, "combination": combination, "fe_linear_abscissa": abscissa, "duration": s.duration, "runs": {}}


def replay_task(scenario: Scenario, scheme: str, combination: dict[str, float], plant: str) -> dict:
    """The scaled combination as a time simulation on ``plant`` (its row); a stepping plant takes the
    delay in whole periods (rounded)."""
    from harness.closed_loop.runner import run_closed_loop

    with threadpool_limits(limits=1, user_api="blas"):
        s = replace(scenario, scheme=scheme)
        values = dict(combination)
        note = None
        if not PLANTS[plant].linear and "delay" in values:
            periods = round(values["delay"] / s.control_period)
            if abs(values["delay"] - periods * s.control_period) > 1e-15:
                note = f"delay {values['delay']:.6g} s replayed as {periods} whole period(s): the {plant} plant steps whole periods"
            values["delay"] = periods * s.control_period
        try:
            summary = run_closed_loop(replace(s, plant=plant, initial="tip-load", **values)).summary()
        except Exception as error:  # noqa: BLE001 - a plant that cannot run it says why, in its row
            return {"error": f"{type(error).__name__}: {error}", "note": note}
        return summary.row("stable", "spectral_abscissa", "physics_abscissa", "growth_rate", "growth_resolution",
                           "diverged", "diverged_at", "tip_rms_first", "tip_rms_last", "wall_s") | {"note": note}


class Runner:
    """Tasks on a Dask client, or in this process (client None): submitted (queued on the client,
    so that later stages overlap the tasks still running) and gathered in order."""

    def __init__(self, client=None) -> None:
        self.client = client

    def submit(self, calls: list[tuple]) -> list:
        if self.client is None:
            return calls  # run when gathered
        return [self.client.submit(f, *args, pure=False) for f, *args in calls]

    def gather(self, submitted: list) -> list:
        if self.client is None:
            return [f(*args) for f, *args in submitted]
        return self.client.gather(submitted)

    def map(self, calls: list[tuple]) -> list:
        return self.gather(self.submit(calls))


def margin_row(scenario: Scenario, m: Margin, ranges: dict) -> dict:
    rel = relative(m)
    row = {"nominal": m.nominal, "lower": m.lower.value, "upper": m.upper.value, "search": list(m.search),
           "searched": [m.lower.searched_to, m.upper.searched_to],
           "searched_units": [normalised(scenario, m.parameter, v, ranges) for v in (m.lower.searched_to, m.upper.searched_to)],
           "evaluations": m.evaluations}
    for side in ("lower", "upper"):
        limit = getattr(m, side)
        row[f"{side}_units"] = None if limit.value is None else normalised(scenario, m.parameter, limit.value, ranges)
        row[f"{side}_relative"] = rel[side]
        row[f"{side}_mode"] = limit.mode
        row[f"{side}_stopped"] = limit.stopped
    return row


def margin_calls(scenario: Scenario, schemes: tuple[str, ...], parameters: tuple[str, ...], cache: str | None) -> list[tuple]:
    """analyse's first stage: the nominal verdicts and a margins task per parameter (one for both
    loop gains, whose loops are the same)."""
    gains = tuple(p for p in parameters if p in LOOP_GAINS)
    groups = [(p,) for p in parameters if p not in LOOP_GAINS] + ([gains] if gains else [])
    return [(nominal_task, scenario, schemes, cache)] + [(margins_task, scenario, schemes, g, cache) for g in groups]


def analyse(scenario: Scenario, schemes: tuple[str, ...], parameters: tuple[str, ...], ranges: dict, *,
            runner: Runner, cache: str | None = None, worst: bool = True, replay_plants: tuple[str, ...] = (),
            submitted: list | None = None) -> dict:
    """The robustness payload of one plant (scenario.plant): see the README's `robust` section.
    ``submitted``: margin_calls already submitted to ``runner`` (the plants' work overlaps, so only
    the whole command's wall time means anything: robust.json's top-level wall_s)."""
    if submitted is None:
        submitted = runner.submit(margin_calls(scenario, schemes, parameters, cache))
    results = runner.gather(submitted)
    nominal, per_parameter = results[0], {p: m for group in results[1:] for p, m in group.items()}
    out = {"plant": scenario.plant, "schemes": {}}
    stable = [s for s in schemes if nominal[s]["stable"]]
    for s in schemes:
        out["schemes"][s] = {
            "stable_at_nominal": nominal[s]["stable"], "nominal_abscissa": nominal[s]["abscissa"],
            "nominal_mode": nominal[s]["mode"],
            "margins": {p: margin_row(scenario, per_parameter[p][s], ranges) for p in parameters} if nominal[s]["stable"]
            else None,
        }
        if not nominal[s]["stable"]:
            out["schemes"][s]["note"] = UNSTABLE_NOTE
    if worst and stable:
        axis = {s: {p: (per_parameter[p][s].lower.value, per_parameter[p][s].upper.value) for p in parameters} for s in stable}
        cases, replays = worst_cases(scenario, stable, parameters, ranges, axis, runner, replay_plants)
        for s, case in zip(stable, cases):
            out["schemes"][s]["worst_case"] = case.row() | ({"replay": replays[s]} if s in replays else {})
    for s in schemes:
        out["schemes"][s].setdefault("worst_case", None)
    return out


def share_task(scenario: Scenario, fe: dict, simulator: Scenario, ranges: dict, parameters: tuple[str, ...]) -> dict:
    with threadpool_limits(limits=1, user_api="blas"):
        return share_of_margin(scenario, fe, simulator, ranges, parameters)


def share_of_margin(scenario: Scenario, fe: dict, simulator: Scenario, ranges: dict, parameters: tuple[str, ...]) -> dict:
    """The simulator's measured difference from FE (mode frequencies, static compliance actuator to
    sensor) as equivalent parameter values, in normalised units and, for the equivalents among the
    ``parameters`` varied, as a fraction of each scheme's margin in that parameter and of its
    worst-case size (None where no equivalent was varied)."""
    from harness.robust.simulators import linearised
    from plants.registry import plant_modes

    fe_scenario = replace(scenario, plant=REFERENCE)
    A_f, B_f, C_f = fe_model(fe_scenario)
    A_s, B_s, C_s = linearised(simulator)
    freq = [np.array(plant_modes(s.plant, s.plant_spec(), PAPER_MODES, **s.plant_options())["lambda"]) for s in (fe_scenario, simulator)]
    offsets = freq[1] / freq[0] - 1
    static = [float(-(C @ np.linalg.solve(A, B))[0, 0]) for A, B, C in ((A_f, B_f, C_f), (A_s, B_s, C_s))]
    equivalent = {"ei_factor": float((1 + offsets[0]) ** 2), "actuator_gain": static[1] / static[0]}
    units = {p: normalised(scenario, p, v, ranges) for p, v in equivalent.items()}
    out = {"frequency_offsets": offsets.tolist(), "static_compliance_ratio": static[1] / static[0],
           "equivalent": equivalent, "units": units, "schemes": {}}
    varied = [p for p in units if p in parameters]
    for s, row in fe["schemes"].items():
        fractions = {}
        for p in varied:
            margin = (row["margins"] or {}).get(p)
            limit = None if margin is None else margin.get("upper_units" if units[p] >= 0 else "lower_units")
            fractions[p] = None if limit is None else abs(units[p]) / abs(limit)
        size = (row.get("worst_case") or {}).get("size")
        combined = max((abs(units[p]) for p in varied), default=None)
        out["schemes"][s] = {"fraction_of_margin": fractions,
                             "fraction_of_worst_case": None if size is None or combined is None else combined / size}
    return out
