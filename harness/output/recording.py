"""Rerun recordings: one explicit RecordingStream per recording file, default blueprint saved
first, whole arrays sent with send_columns, then flushed and closed before anyone reads it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from harness.closed_loop.runner import RunResult

APPLICATION_ID = "rotating_beam_avc"
BEAM_FRAME_RATE = 1000.0  # Hz of the animated beam (the scalars keep every control step)
BEAM_DISPLAY_DEFLECTION = 0.1  # m: the largest deflection is drawn this big


def entity(kind: str, result: RunResult) -> str:
    return f"/{kind}/{result.scenario.plant}/{result.scenario.scheme}"


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Grid(
            rrb.TimeSeriesView(origin="/tip", name="Tip deflection [m]"),
            rrb.TimeSeriesView(origin="/force", name="Actuator force [N]"),
            rrb.TimeSeriesView(origin="/observer_error", name="Observer error (controlled modes)"),
            rrb.TimeSeriesView(origin="/energy/controlled", name="R_s: controlled-mode energy"),
            rrb.TimeSeriesView(origin="/energy/residual", name="R_r: residual-mode energy"),
            rrb.Spatial3DView(origin="/beam", name="Deformed beam (rotating frame, deflection scaled)"),
            grid_columns=2,
        ),
        collapse_panels=True,
    )


def write_recording(path: Path, results: list[RunResult], *, recording_id: str | None = None) -> Path:
    """Write every run's arrays to one .rrd at ``path`` and close it."""
    path = Path(path)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id or path.stem)
    rec.save(str(path), default_blueprint=blueprint())
    peak = max((float(np.max(np.abs(r.field[:, 0]))) for r in results if r.field.size), default=0.0)
    scale = BEAM_DISPLAY_DEFLECTION / peak if peak > 0 else 1.0
    rec.log("/beam", rr.TextDocument(f"Transverse deflection drawn {scale:.4g} times its size."), static=True)
    for result in results:
        _log_run(rec, result, scale)
    rec.flush()
    rec.disconnect()
    return path


def _log_run(rec: rr.RecordingStream, result: RunResult, scale: float) -> None:
    label = f"{result.scenario.plant} {result.scenario.scheme}"
    steps = np.arange(len(result.time))
    indexes = [rr.TimeColumn("sim_time", duration=result.time), rr.TimeColumn("step", sequence=steps)]

    def series(kind: str, values: np.ndarray, names: list[str]) -> None:
        path = entity(kind, result)
        rec.log(path, rr.SeriesLines(names=names), static=True)
        rec.send_columns(path, indexes=indexes, columns=rr.Scalars.columns(scalars=values))

    s = result.estimate.shape[1] // 2
    series("tip", result.tip, [label])
    series("force", result.force if result.force.shape[1] > 1 else result.force[:, 0], [label])
    series("observer_error", result.observer_error,
           [f"{label} mode {k + 1} rate" for k in range(s)] + [f"{label} mode {k + 1} disp" for k in range(s)])
    series("energy/controlled", result.controlled_energy, [label])
    series("energy/residual", result.residual_energy, [label])

    stride = max(1, round(1.0 / (BEAM_FRAME_RATE * result.scenario.control_period)))
    frames = steps[::stride]
    x = np.linspace(0.0, result.scenario.design_beam().length, result.field.shape[2])
    strips = [np.column_stack([x, scale * result.field[k, 0], np.zeros_like(x)]) for k in frames]
    rec.send_columns(
        entity("beam", result),
        indexes=[rr.TimeColumn("sim_time", duration=result.time[frames]), rr.TimeColumn("step", sequence=frames)],
        columns=rr.LineStrips3D.columns(strips=strips),
    )


def read_scalars(path: Path, entity_path: str, timeline: str = "step") -> tuple[np.ndarray, np.ndarray]:
    """Read one scalar entity back from an .rrd: (timeline values, scalars (n, k))."""
    from rerun.chunk import RrdReader

    index, values = [], []
    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path != entity_path or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        column = next(name for name in batch.schema.names if name.endswith("Scalars:scalars"))
        index.append(batch.column(timeline).cast(pa.int64()).to_numpy())
        values.append(np.vstack(batch.column(column).to_pylist()))
    if not index:
        raise KeyError(f"no scalars at {entity_path} in {path}")
    i, v = np.concatenate(index), np.concatenate(values)
    order = np.argsort(i, kind="stable")
    return i[order], v[order]
