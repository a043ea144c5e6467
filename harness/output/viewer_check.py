"""Open recordings in Rerun's own web viewer in headless Chromium, screenshot every tab, and fail
if a screenshot is blank or a view shows none of its data.

``python -m harness.output.viewer_check [RRD ...] [--out DIR]`` (``make viewer-check``). The
viewer is served on 127.0.0.1 only; Chromium (Debian's ``chromium``, installed with apt-get when
missing) renders it with SwiftShader and is driven over the DevTools protocol on a pipe, so
nothing but the standard library and Pillow is needed. The layout to check is read back from the
recording's own blueprint: its tabs, the views of each tab with their shares of the screen, and
the colour of every series or strip a view shows (entity colours and view overrides). A view
passes when its part of the screenshot holds enough pixels of each of its colours (text, for a
document view), its legend a swatch of every series it shows (a legend cut short by the panel
misses its last entries), its y axis at least two tick labels, and, for a document, when no table
of its markdown (read back from the recording: the canvas holds no text to read) is wider than
the view, nor any ink touches the view's right edge. The run ends cleanly: the live blueprint
stream is closed before the viewer stops, Chromium is closed over DevTools (so it reaps its own
children), and no process of the browser's session is left behind, defunct or not."""

from __future__ import annotations

import argparse
import base64
import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--hide-scrollbars", "--disable-crash-reporter", "--disable-breakpad")
WINDOW = (1600, 1000)  # CSS pixels of the page
LOAD_TIMEOUT = 600.0  # s for a recording to load under SwiftShader on 2 busy cores (tens of seconds when idle)
TAB_TIMEOUT = 120.0  # s for a tab to draw after its title is clicked
TOP_PANEL = 40  # px of the viewer's top panel, left out when comparing screenshots
SETTLE = 4.0  # s between screenshots that must agree before one is taken as settled
COLOUR_DISTANCE = 40  # RGB distance of a pixel that counts as a series' colour (anti-aliasing)
MIN_COLOUR_PIXELS = 150  # a series drawn across a view leaves far more; a legend swatch or key dot far fewer
MIN_TEXT_PIXELS = 2000
BLANK_FRACTION = 0.985  # a screenshot whose most common colour covers more than this is blank
TITLE_BAR = 30  # px of a view's title bar, left out of its checked area
CRASH_HANDLER = "chrome_crashpad_handler"
LEGEND_WIDTH = 260  # px from a time-series view's right edge that its legend (top right) can take
LEGEND_ROW = 23  # px from one legend entry to the next (measured on Rerun 0.46's web viewer)
MIN_SWATCH_PIXELS = 12  # a legend entry's colour dot (~8 px across)
TICK_STRIP = (2, 48)  # px from a time-series view's left edge where its y tick labels are drawn
AXIS_LABELS = 22  # px at a time-series view's bottom that its time tick labels take
CHAR_WIDTH = 6.8  # px of an average character of the document's body text (measured: a 74-character row, 620 px)
CELL_PADDING = 14.0  # px a table cell adds to its text


# ---- what the recording's blueprint says should be on screen ------------------------------------


@dataclass
class View:
    item: str  # its blueprint entity, view/<id>
    name: str
    kind: str  # Rerun's view class: TimeSeries, Spatial2D, TextDocument, ...
    rect: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)  # x0, y0, x1, y1 as fractions of the tab
    colours: dict[str, tuple[int, int, int]] = field(default_factory=dict)  # entity -> RGB
    text: str = ""  # a document view's markdown


@dataclass
class Tab:
    name: str
    views: list[View]


def expected_tabs(path: Path) -> list[Tab]:
    """The root container's tabs with their views, read back from the .rrd's blueprint."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    blueprint = _latest(reader.stream(store=reader.blueprints()[0]))
    recording = _latest(reader.stream(), static_only=True)
    entity_colours = {}
    for entity, components in recording.items():
        for name, value in components.items():
            if name.endswith(":colors") and value:
                entity_colours[entity] = _rgb(value[0])
    root = "container/" + str(uuid.UUID(bytes=bytes(blueprint["/viewport"]["ViewportBlueprint:root_container"][0])))
    top = blueprint["/" + root]
    if top.get("ContainerBlueprint:container_kind") != [1]:
        raise SystemExit(f"{path}: the blueprint's root is not a Tabs container")
    tabs = []
    for child in top["ContainerBlueprint:contents"]:
        views: list[View] = []
        _place(blueprint, child, (0.0, 0.0, 1.0, 1.0), views)
        for view in views:
            view.colours = _view_colours(blueprint, view, entity_colours)
            if view.kind == "TextDocument":
                origin = blueprint["/" + view.item].get("ViewBlueprint:space_origin", ["/"])[0]
                view.text = next((v[0] for k, v in recording.get(origin, {}).items() if k.endswith(":text") and v), "")
        tabs.append(Tab(_name(blueprint, child), views))
    return tabs


def _latest(stream, static_only: bool = False) -> dict[str, dict[str, list]]:
    """entity -> component -> its last logged batch (a list), for the small static and blueprint data."""
    table: dict[str, dict[str, list]] = {}
    for chunk in stream:
        if static_only and not chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        entry = table.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            if ":" in name:
                values = [v for v in batch.column(name).to_pylist() if v is not None]
                if values:
                    entry[name] = values[-1]
    return table


def _rgb(packed: int) -> tuple[int, int, int]:
    return (packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255


def _name(blueprint: dict, item: str) -> str:
    entry = blueprint["/" + item]
    return (entry.get("ContainerBlueprint:display_name") or entry.get("ViewBlueprint:display_name") or [item])[0]


def _place(blueprint: dict, item: str, rect: tuple, views: list[View]) -> None:
    """Split ``rect`` as the container does (shares along its direction, grid cells row-major)."""
    entry = blueprint["/" + item]
    if item.startswith("view/"):
        views.append(View(item, _name(blueprint, item), entry["ViewBlueprint:class_identifier"][0], rect))
        return
    kind, children = entry["ContainerBlueprint:container_kind"][0], entry["ContainerBlueprint:contents"]
    x0, y0, x1, y1 = rect
    if kind == 4:  # grid
        columns = (entry.get("ContainerBlueprint:grid_columns") or [int(np.ceil(np.sqrt(len(children))))])[0]
        rows = int(np.ceil(len(children) / columns))
        for i, child in enumerate(children):
            r, c = divmod(i, columns)
            _place(blueprint, child, (x0 + (x1 - x0) * c / columns, y0 + (y1 - y0) * r / rows,
                                      x0 + (x1 - x0) * (c + 1) / columns, y0 + (y1 - y0) * (r + 1) / rows), views)
        return
    if kind == 1:  # nested tabs: only the active one shows
        _place(blueprint, entry.get("ContainerBlueprint:active_tab", children)[0], rect, views)
        return
    shares = entry.get("ContainerBlueprint:col_shares" if kind == 2 else "ContainerBlueprint:row_shares") or [1.0] * len(children)
    edges = np.concatenate([[0.0], np.cumsum(shares)]) / np.sum(shares)
    for child, a, b in zip(children, edges[:-1], edges[1:]):
        sub = (x0 + (x1 - x0) * a, y0, x0 + (x1 - x0) * b, y1) if kind == 2 else (x0, y0 + (y1 - y0) * a, x1, y0 + (y1 - y0) * b)
        _place(blueprint, child, sub, views)


def _view_colours(blueprint: dict, view: View, entity_colours: dict) -> dict:
    """Colour of each time-varying entity the view shows: its override in the view, else its own."""
    item = view.item
    query = blueprint.get(f"/{item}/ViewContents", {}).get("ViewContents:query", [])
    origin = blueprint["/" + item].get("ViewBlueprint:space_origin", ["/"])[0]
    paths = []
    for expression in query:
        expression = expression.removeprefix("+ ").replace("$origin", origin.rstrip("/"))
        if expression.endswith("/**"):
            prefix = expression[:-3]
            paths += [e for e in entity_colours if e == prefix or e.startswith(prefix.rstrip("/") + "/")]
        else:
            paths.append(expression)
    colours = {}
    for path in paths:
        override = next((v for k, comps in blueprint.items() if k.startswith(f"/{item}/ViewContents/overrides{path}/visualizers/")
                         for n, v in comps.items() if n.endswith(":colors")), None)
        colour = _rgb(override[0]) if override else entity_colours.get(path)
        if colour is not None and not path.endswith(("/undeformed", "/key", "/range", "/marks")):  # grey furniture
            colours[path] = colour
    return colours


# ---- the browser ----------------------------------------------------------------------------------


class Browser:
    """Headless Chromium driven over the DevTools protocol on a pipe (fds 3 and 4 of the child)."""

    def __init__(self, chromium: str, log: Path) -> None:
        self.profile = tempfile.mkdtemp(prefix="viewer-check-profile-")
        child_in, self._out = os.pipe()
        self._in, child_out = os.pipe()

        def pipes_to_3_and_4() -> None:
            a, b = os.dup(child_in), os.dup(child_out)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.log = open(log, "w")  # noqa: SIM115 (closed in close())
        before = set(named_processes(CRASH_HANDLER))
        _become_subreaper()  # the browser's orphaned children come to this process, which reaps them
        self.process = subprocess.Popen(
            [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={self.profile}", f"--window-size={WINDOW[0]},{WINDOW[1]}",
             "--remote-debugging-pipe", "about:blank"],
            pass_fds=(3, 4), preexec_fn=pipes_to_3_and_4, stdout=self.log, stderr=self.log, start_new_session=True)
        os.close(child_in)
        os.close(child_out)
        self._id, self._buffer = 0, b""
        page = next(t for t in self.call("Target.getTargets")["targetInfos"] if t["type"] == "page")
        self.session = self.call("Target.attachToTarget", targetId=page["targetId"], flatten=True)["sessionId"]
        # its crash handler detaches into a session of its own (and keeps its database outside the profile)
        self.helpers = set(named_processes(CRASH_HANDLER)) - before
        self.page("Emulation.setDeviceMetricsOverride", width=WINDOW[0], height=WINDOW[1], deviceScaleFactor=1, mobile=False)

    def call(self, method: str, session: str | None = None, **params) -> dict:
        self._id += 1
        message = {"id": self._id, "method": method, "params": params} | ({"sessionId": session} if session else {})
        os.write(self._out, json.dumps(message).encode() + b"\0")
        while True:
            while b"\0" not in self._buffer:
                chunk = os.read(self._in, 1 << 20)
                if not chunk:
                    raise RuntimeError(f"chromium exited (see {self.log.name})")
                self._buffer += chunk
            text, _, self._buffer = self._buffer.partition(b"\0")
            reply = json.loads(text)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error'].get('message')}")
                return reply["result"]

    def page(self, method: str, **params) -> dict:
        return self.call(method, session=self.session, **params)

    def screenshot(self) -> np.ndarray:
        from io import BytesIO

        from PIL import Image

        for attempt in range(10):  # right after a navigation the page is briefly not attached
            try:
                data = base64.b64decode(self.page("Page.captureScreenshot", format="png")["data"])
                break
            except RuntimeError:
                if attempt == 9:
                    raise
                time.sleep(1.0)
        return np.asarray(Image.open(BytesIO(data)).convert("RGB"))

    def close(self) -> list[str]:
        """Close the browser over DevTools (it ends and reaps its own children), kill what is left;
        what was left behind (processes of its session, defunct ones included)."""
        try:
            self.call("Browser.close")
            self.process.wait(20)
        except (RuntimeError, OSError, subprocess.TimeoutExpired):
            pass
        stop(self.process)
        left = session_processes(self.process.pid) | profile_processes(self.profile)
        deadline = time.monotonic() + 5.0
        while (helpers := self.helpers & set(named_processes(CRASH_HANDLER))) and time.monotonic() < deadline:
            time.sleep(0.2)
        for pid in [*left, *helpers]:  # killed, and reaped here (this process is their subreaper)
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        time.sleep(0.5)
        for pid in [*left, *helpers]:
            with contextlib.suppress(ChildProcessError, OSError):
                os.waitpid(pid, os.WNOHANG)
        left = session_processes(self.process.pid) | profile_processes(self.profile)
        for fd in (self._in, self._out):
            with contextlib.suppress(OSError):
                os.close(fd)
        self.log.close()
        shutil.rmtree(self.profile, ignore_errors=True)
        return [f"chromium left {len(left)} process(es) behind ({', '.join(left.values())})"] if left else []


def chromium() -> str:
    """Debian's chromium, installed with apt-get when it is missing."""
    found = shutil.which("chromium")
    if found:
        return found
    sudo = [] if os.geteuid() == 0 else ["sudo"]
    print("chromium not found: installing Debian's chromium package with apt-get", flush=True)
    env = os.environ | {"DEBIAN_FRONTEND": "noninteractive"}
    subprocess.run([*sudo, "apt-get", "update", "-q"], check=True, env=env)
    subprocess.run([*sudo, "apt-get", "install", "-y", "-q", "--no-install-recommends", "chromium"], check=True, env=env)
    found = shutil.which("chromium")
    if not found:
        raise SystemExit("apt-get installed chromium but it is not on PATH")
    return found


def stop(process: subprocess.Popen) -> None:
    """End a process started in its own session, with every child it started."""
    for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 5)):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            return
        try:
            process.wait(wait)
            return
        except subprocess.TimeoutExpired:
            continue


def session_processes(session: int) -> dict[int, str]:
    """pid -> 'name state' of every process in the session ``session`` (Linux /proc; Z: defunct)."""
    found = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        name, fields = text[text.index("(") + 1: text.rindex(")")], text[text.rindex(")") + 2:].split()
        if int(fields[3]) == session:  # fields after the name: state, ppid, pgrp, session
            found[int(stat.parent.name)] = f"{name} {fields[0]}"
    return found


def _become_subreaper() -> None:
    """Linux: orphans of this process's descendants are re-parented to it (not to an init that may
    never reap them in a container), so the browser leaves no defunct process behind."""
    import ctypes

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0)  # PR_SET_CHILD_SUBREAPER


def named_processes(name: str) -> list[int]:
    """pids of the processes whose name (as /proc/<pid>/comm has it, 15 characters) starts ``name``."""
    found = []
    for comm in Path("/proc").glob("[0-9]*/comm"):
        with contextlib.suppress(OSError):
            if comm.read_text().strip().startswith(name[:15]):
                found.append(int(comm.parent.name))
    return found


def profile_processes(profile: str) -> dict[int, str]:
    """pid -> name of processes whose command line names the browser profile (its crash handler
    starts a session of its own)."""
    found = {}
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            text = cmdline.read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if profile in text:
            found[int(cmdline.parent.name)] = text.split(" ", 1)[0].rsplit("/", 1)[-1]
    return found


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ---- screen geometry and checks -------------------------------------------------------------------


def blank(image: np.ndarray) -> bool:
    colours, counts = np.unique(image.reshape(-1, 3), axis=0, return_counts=True)
    return counts.max() / counts.sum() > BLANK_FRACTION


def _background(image: np.ndarray) -> np.ndarray:
    return np.median(image[:, : image.shape[1] // 2].reshape(-1, 3), axis=0)


def _separators(image: np.ndarray) -> list[int]:
    """Rows drawn as one full-width line (panel borders)."""
    background = _background(image)
    rows = np.median(image, axis=1)
    return [y for y in range(image.shape[0]) if np.abs(rows[y] - background).sum() > 20]


def tab_bar(image: np.ndarray) -> tuple[int, int]:
    """(top, bottom) of the tab bar: the first band of ink below the top panel's border."""
    separators = _separators(image)
    top = next(y for y in separators if y > 10) + 1
    ink = _ink(image[top: top + 60])
    rows = np.flatnonzero(ink.sum(1) > 3)
    return top + rows[0], top + rows[0] + np.flatnonzero(np.diff(rows) > 1)[0] + 1 if np.any(np.diff(rows) > 1) else top + rows[-1]


def _ink(part: np.ndarray) -> np.ndarray:
    return np.abs(part.astype(int) - _background(part)).sum(-1) > 60


def tab_centres(image: np.ndarray, count: int) -> list[tuple[float, float]]:
    """Centres of the ``count`` tab titles: groups of inked columns in the tab bar."""
    top, bottom = tab_bar(image)
    columns = np.flatnonzero(_ink(image[top:bottom + 1]).any(0))
    groups = np.split(columns, np.flatnonzero(np.diff(columns) > 14) + 1)
    if len(groups) < count:
        raise RuntimeError(f"found {len(groups)} tab titles, expected {count}")
    return [((g[0] + g[-1]) / 2, (top + bottom) / 2) for g in groups[:count]]


def content_area(image: np.ndarray) -> tuple[int, int, int, int]:
    """Pixels of the tab's content: below the tab bar, above the time panel's top border (the first
    row drawn in the top panel's border colour in the bottom fifth: the expanded time panel is
    ~15 % of the height, and no split of these blueprints lies that low)."""
    _, bar_bottom = tab_bar(image)
    height = image.shape[0]
    separators = _separators(image)
    rows = np.median(image, axis=1)
    border = rows[separators[0]]
    bottom = next((y for y in separators if y > 0.78 * height and np.abs(rows[y] - border).sum() <= 3), height)
    return 0, bar_bottom + 4, image.shape[1], bottom


def _view_pixels(image: np.ndarray, area: tuple[int, int, int, int], view: View) -> np.ndarray:
    x0, y0, x1, y1 = area
    fx0, fy0, fx1, fy1 = view.rect
    left, right = int(x0 + (x1 - x0) * fx0) + 8, int(x0 + (x1 - x0) * fx1) - 8
    top, bottom = int(y0 + (y1 - y0) * fy0) + TITLE_BAR, int(y0 + (y1 - y0) * fy1) - 8
    return image[top:bottom, left:right]


def check_view(image: np.ndarray, area: tuple[int, int, int, int], view: View) -> str | None:
    """None when the view's part of the screen shows its data, else why not."""
    part = _view_pixels(image, area, view).astype(int)
    if part.size == 0:
        return "no room on screen"
    if view.kind == "TextDocument":
        text = int(_ink(part).sum())
        return None if text >= MIN_TEXT_PIXELS else f"{text} text pixels (need {MIN_TEXT_PIXELS})"
    if not view.colours:
        return "the blueprint gives it no coloured data"
    drawn = {entity: int((np.abs(part - np.array(colour)).sum(-1) <= COLOUR_DISTANCE).sum())
             for entity, colour in view.colours.items()}
    if max(drawn.values()) < MIN_COLOUR_PIXELS:
        return "no data drawn: " + ", ".join(f"{e} {n} px of {view.colours[e]}" for e, n in drawn.items())
    return None


def _view_box(area: tuple[int, int, int, int], view: View) -> tuple[int, int, int, int]:
    """The view's pixels on screen (left, top, right, bottom), title bar included."""
    x0, y0, x1, y1 = area
    fx0, fy0, fx1, fy1 = view.rect
    return int(x0 + (x1 - x0) * fx0), int(y0 + (y1 - y0) * fy0), int(x0 + (x1 - x0) * fx1), int(y0 + (y1 - y0) * fy1)


def swatches(part: np.ndarray, colour: tuple[int, int, int]) -> list[tuple[float, float]]:
    """Centres (x, y) of legend swatches of ``colour`` in ``part``: compact dots (a data line of
    that colour is long or thin), clear of the part's edges."""
    from scipy import ndimage

    mask = np.abs(part.astype(int) - np.array(colour)).sum(-1) <= COLOUR_DISTANCE
    labels, count = ndimage.label(mask)
    found = []
    for index, box in enumerate(ndimage.find_objects(labels), 1):
        rows, columns = box
        height, width = rows.stop - rows.start, columns.stop - columns.start
        touches = rows.start == 0 or columns.start == 0 or rows.stop == part.shape[0] or columns.stop == part.shape[1]
        filled = (labels[box] == index).sum()
        if not touches and 5 <= height <= 14 and 5 <= width <= 14 and filled >= 2 * MIN_SWATCH_PIXELS and filled >= 0.5 * height * width:
            found.append(((columns.start + columns.stop) / 2, (rows.start + rows.stop) / 2))
    return found


def missing_from_legend(image: np.ndarray, area: tuple[int, int, int, int], view: View) -> list[str]:
    """Entities of a time-series view with no swatch of their colour in its legend (top right):
    the legend's column of dots is where most colours have a dot; each colour must be drawn in
    that column (data under the legend is blended with its background, a dot is not). A legend
    the panel cuts short misses its last entries."""
    left, top, right, bottom = _view_box(area, view)
    part = image[top + TITLE_BAR: bottom - AXIS_LABELS, max(left, right - LEGEND_WIDTH): right]
    centres = [round(x) for c in view.colours.values() for x, _ in swatches(part, c)]
    if not centres:
        return list(view.colours)
    column = max(centres, key=lambda x: sum(abs(x - other) <= 2 for other in centres))
    # the legend's rows only: below it a data line crossing the column is drawn in full colour
    strip = part[: LEGEND_ROW * len(view.colours) + 12, max(0, column - 3): column + 4].astype(int)
    return [e for e, c in view.colours.items()
            if int((np.abs(strip - np.array(c)).sum(-1) <= COLOUR_DISTANCE).sum()) < MIN_SWATCH_PIXELS]


def tick_labels(image: np.ndarray, area: tuple[int, int, int, int], view: View) -> int:
    """How many y tick labels a time-series view shows: bands of grey text rows in the strip at its
    left edge (data lines are coloured, grid lines light; neither is dark and grey)."""
    left, top, right, bottom = _view_box(area, view)
    part = image[top + TITLE_BAR: bottom - AXIS_LABELS, left + TICK_STRIP[0]: left + TICK_STRIP[1]].astype(int)
    if part.size == 0:
        return 0
    background = _background(part)
    grey = (part.max(-1) - part.min(-1)) < 24
    text = grey & (np.abs(part - background).sum(-1) > 90)  # faded labels of the finer steps too
    rows = np.flatnonzero(text.sum(1) >= 2)
    if rows.size == 0:
        return 0
    bands = np.split(rows, np.flatnonzero(np.diff(rows) > 2) + 1)
    return sum(1 for band in bands if 5 <= band[-1] - band[0] + 1 <= 20)


def wide_tables(view: View, width: int) -> list[str]:
    """Tables of a document's markdown wider than ``width`` px (from their longest cell per column:
    the canvas cannot say where a table was cut)."""
    found, table = [], []
    for line in [*view.text.splitlines(), ""]:
        if line.startswith("|"):
            if set(line.strip()) <= set("|-: "):  # the header's rule
                continue
            table.append([c.strip().replace("**", "").replace("\\|", "|") for c in line.strip().strip("|").split(" | ")])
            continue
        if table:
            body = table
            columns = max(len(row) for row in body)
            widths = [max(len(row[i]) if i < len(row) else 0 for row in body) for i in range(columns)]
            needed = sum(CHAR_WIDTH * w + CELL_PADDING for w in widths)
            if needed > width:
                found.append(f"table '{' | '.join(body[0])[:60]}' needs ~{needed:.0f} px of {width}")
            table = []
    return found


def cut_at_right(image: np.ndarray, area: tuple[int, int, int, int], view: View) -> bool:
    """Ink in the last columns inside a document view: text or a table running off its right edge."""
    left, top, right, bottom = _view_box(area, view)
    part = image[top + TITLE_BAR: bottom - 8, right - 14: right - 6]
    return bool(_ink(part).sum(0).max(initial=0) > 6) if part.size else False


def layout_problems(image: np.ndarray, area: tuple[int, int, int, int], tab: Tab) -> list[str]:
    """What a reader cannot read without zooming: a legend missing a series, a y axis with fewer
    than two tick labels, a document table wider than its view or cut at its right edge."""
    found = []
    for view in tab.views:
        if view.kind == "TimeSeries" and view.colours:
            if missing := missing_from_legend(image, area, view):
                found.append(f"view {view.name!r}: legend misses {', '.join(missing)}")
            if (ticks := tick_labels(image, area, view)) < 2:
                found.append(f"view {view.name!r}: {ticks} y tick label(s), need 2")
        if view.kind == "TextDocument":
            left, _, right, _ = _view_box(area, view)
            found += [f"view {view.name!r}: {why}" for why in wide_tables(view, right - left - 24)]
            if cut_at_right(image, area, view):
                found.append(f"view {view.name!r}: ink at its right edge (cut off)")
    return found


def hidden_series(image: np.ndarray, area: tuple[int, int, int, int], view: View) -> list[str]:
    """Entities of a view whose colour is not on screen (drawn under another series, or absent)."""
    part = _view_pixels(image, area, view).astype(int)
    return [e for e, c in view.colours.items() if int((np.abs(part - np.array(c)).sum(-1) <= COLOUR_DISTANCE).sum()) < MIN_COLOUR_PIXELS]


# ---- the run --------------------------------------------------------------------------------------


def settled(browser: Browser, timeout: float, ready) -> np.ndarray:
    """The first screenshot that equals the one before it below the top panel (the top panel shows
    a latency counter) and that ``ready`` accepts; the last one when ``timeout`` s pass first."""
    deadline = time.monotonic() + timeout
    previous = browser.screenshot()
    while True:
        time.sleep(SETTLE)
        image = browser.screenshot()
        if np.array_equal(image[TOP_PANEL:], previous[TOP_PANEL:]) and not blank(image) and ready(image):
            return image
        if time.monotonic() > deadline:
            return image
        previous = image


def problems(image: np.ndarray, tab: Tab, count: int, previous: np.ndarray | None, layout: bool = True) -> list[str]:
    """What is wrong with a screenshot of ``tab`` (one of ``count``; ``previous``: the screenshot of
    the tab before it, which this one must differ from; ``layout``: the readability checks too):
    empty when it passes."""
    if blank(image):
        return ["blank screenshot"]
    try:
        tab_centres(image, count)
    except (RuntimeError, StopIteration, IndexError) as error:
        return [f"no tab bar: {error}"]
    area = content_area(image)
    if previous is not None and np.array_equal(image[area[1]:area[3]], previous[area[1]:area[3]]):
        return ["the tab did not change on screen"]
    found = [f"view {v.name!r}: {why}" for v in tab.views if (why := check_view(image, area, v))]
    return found + (layout_problems(image, area, tab) if layout else [])


def _blueprint_sender(path: Path, grpc: int):
    """send(i): the recording's own blueprint, rebuilt from its layout with tab i active, sent to the
    viewer over the server's gRPC proxy."""
    import rerun as rr

    from harness.output.recording import APPLICATION_ID, blueprint, read_plan

    from rerun.chunk import RrdReader

    layout = read_plan(path)
    # the recording's own id, so the viewer keeps showing its data under the new blueprint
    recording_id = RrdReader(str(path)).recordings()[0].recording_id
    stream = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id, send_properties=False)
    stream.connect_grpc(f"rerun+http://127.0.0.1:{grpc}/proxy")

    def send(index: int) -> None:
        stream.send_blueprint(blueprint(layout, active_tab=index), make_active=True, make_default=False)
        stream.flush()

    def close() -> None:  # before the server stops: no write into a closed transport
        stream.flush()
        stream.disconnect()

    return send, close


def check_recording(path: Path, out: Path, browser_path: str) -> list[str]:
    """Screenshot every tab of ``path`` into ``out``; the list of failures (empty: passed)."""
    from PIL import Image

    tabs = expected_tabs(path)
    rerun = Path(sys.executable).with_name("rerun")
    grpc, web = free_port(), free_port()
    server_log = open(out / f"{path.stem}_rerun.log", "w")  # noqa: SIM115
    # --serve-web, not --web-viewer: that one also opens the system's browser (a second Chromium,
    # left defunct under the server when it exits)
    server = subprocess.Popen([str(rerun), "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc),
                               "--web-viewer-port", str(web), str(path)],
                              stdout=server_log, stderr=server_log, start_new_session=True)
    browser = None
    close_sender = None
    failures = []
    try:
        _wait_for_port(web, server)
        browser = Browser(browser_path, out / f"{path.stem}_chromium.log")
        source = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc}/proxy", safe="")
        started = time.monotonic()
        browser.page("Page.navigate", url=f"http://127.0.0.1:{web}/?url={source}")
        image = settled(browser, LOAD_TIMEOUT, lambda image: not problems(image, tabs[0], len(tabs), None, layout=False))
        print(f"{path.name}: loaded in {time.monotonic() - started:.0f} s", flush=True)
        sender, close_sender = _blueprint_sender(path, grpc)
        previous = None
        for index, tab in enumerate(tabs):
            if index:  # synthetic clicks do not reach egui here, so the tab is chosen by a live blueprint
                sender(index)
                image = settled(browser, TAB_TIMEOUT,
                                lambda image, tab=tab, before=previous: not problems(image, tab, len(tabs), before, layout=False))
            shot = out / f"{path.stem}_{index}_{tab.name}.png"
            Image.fromarray(image).save(shot)
            found = problems(image, tab, len(tabs), previous)
            previous = image
            print(f"  tab {tab.name!r}: {shot}  {'ok' if not found else 'FAILED'}", flush=True)
            failures += [f"{path.name} tab {tab.name!r}: {p}" for p in found]
            if not found:
                area = content_area(image)
                for view in tab.views:
                    if view.colours and (hidden := hidden_series(image, area, view)):
                        print(f"    note: view {view.name!r} shows no pixels of {', '.join(hidden)} (under another series?)")
    finally:
        if close_sender is not None:
            close_sender()
        if browser is not None:
            failures += [f"{path.name}: {p}" for p in browser.close()]
        stop(server)
        server_log.close()
    errors = [line.strip() for line in (out / f"{path.stem}_rerun.log").read_text(errors="replace").splitlines()
              if "ERROR" in line or "transport error" in line]
    failures += [f"{path.name}: the viewer logged {line}" for line in errors]
    return failures


def _wait_for_port(port: int, process: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"rerun exited with status {process.returncode} before serving the viewer")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.5)
    raise RuntimeError(f"the web viewer did not open port {port} within {timeout:g} s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m harness.output.viewer_check", description=__doc__.split("\n\n")[0])
    parser.add_argument("recordings", nargs="*", type=Path, help="recordings to check (default: logs/validate/*.rrd)")
    parser.add_argument("--out", type=Path, default=Path("logs/viewer-check"), help="screenshot folder (default logs/viewer-check)")
    args = parser.parse_args(argv)
    recordings = args.recordings or sorted(Path("logs/validate").glob("*.rrd"))
    if not recordings:
        print("no recordings to check: run `make validate` first, or name .rrd files", file=sys.stderr)
        return 2
    missing = [str(p) for p in recordings if not p.is_file()]
    if missing:
        print(f"no such recording: {', '.join(missing)}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # so the viewer and browser are stopped on the way out
    browser = chromium()
    failures = []
    for path in recordings:
        failures += check_recording(path, args.out, browser)
    for failure in failures:
        print("FAIL", failure)
    print(f"{len(recordings)} recording(s) checked, {len(failures)} problem(s); screenshots in {args.out}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
