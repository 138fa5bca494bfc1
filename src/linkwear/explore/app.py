"""The explorer's Bokeh document: controls, live views, the pinned baseline, the front, the URL and export.

One :class:`ExplorerApp` per browser session. Every callback goes through :meth:`ExplorerApp._guarded`: a
:class:`~linkwear.errors.LinkwearError` (a bad value) becomes the inline message of its field, anything else a
one-line message on the page and one line in the server's log (never a traceback). A design that does not
assemble keeps the last good design drawn, writes the failing step and crank-angle range on the drawing and
marks that range on the crank circle and the cycle plots.
"""

from __future__ import annotations

import base64
import html
import logging
import math

import numpy as np
from bokeh.layouts import column, row
from bokeh.models import (
    AnnularWedge,
    BoxAnnotation,
    Button,
    ColumnDataSource,
    CustomJS,
    Div,
    FactorRange,
    Label,
    Range1d,
    Select,
    Slider,
    Span,
    TapTool,
    TextInput,
    Toggle,
)
from bokeh.palettes import Category10_10
from bokeh.plotting import figure

from ..errors import InvalidInputError, LinkwearError
from ..evaluate import MAX_LOAD_N
from . import model
from .model import LENGTH_SPAN, LOAD_SLIDER_MAX_N, Design, View

log = logging.getLogger("linkwear.explore")

GHOST = "#9a9a9a"
FAIL = "#c0392b"
PLAY_PERIOD_MS = 60
LINKAGE_ASPECT = 460 / 340
"""Width / height of the linkage plot's frame (the plot less its axes), for equal scales on x and y."""
PLAY_STEP_DEG = 6

_URL_JS = """
const q = state.data.url[0];
if (q && window.history && window.history.replaceState) {
  window.history.replaceState(null, "", window.location.pathname + "?" + q);
}
"""

_DOWNLOAD_JS = """
const d = src.data;
if (!d.name || d.name.length === 0) { return; }
const bytes = Uint8Array.from(atob(d.content[0]), c => c.charCodeAt(0));
const blob = new Blob([bytes], {type: d.mime[0]});
const a = document.createElement("a");
a.href = URL.createObjectURL(blob);
a.download = d.name[0];
document.body.appendChild(a);
a.click();
setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
"""


def export_function():
    """The in-memory export of :mod:`linkwear.report.parts_files` (or ``parts``), or None if it is not there."""
    try:
        from ..report.parts_files import export_bytes
    except ImportError:
        try:
            from ..report.parts import export_bytes
        except ImportError:
            return None
    return export_bytes


def _field(name: str, title: str, value: float, low: float, high: float, step: float):
    """A slider, a number field and its (empty) inline message, named for the page and the tests."""
    slider = Slider(
        title=title,
        start=low,
        end=high,
        value=value,
        step=step,
        width=200,
        name=f"slider-{name}",
        css_classes=[f"lw-slider-{name}"],
    )
    text = TextInput(value=f"{value:g}", width=90, name=f"field-{name}", css_classes=[f"lw-field-{name}"])
    classes = ["lw-message", f"lw-message-{name}"]
    message = Div(text="", width=300, height=30, name=f"message-{name}", css_classes=classes)
    message.styles = {"color": FAIL, "font-size": "12px"}
    return slider, text, message


class ExplorerApp:
    """The page of one session: ``subject`` (:class:`~.model.Subject`), ``start`` design, optional ``front``
    (:class:`~.results.Front`) and ``baseline`` design (the ghost; default the start)."""

    def __init__(self, subject, start: Design, *, front=None, baseline: Design | None = None, query=None):
        self.subject, self.front = subject, front
        self.design = start
        self.view: View | None = None
        self.baseline_view: View | None = None
        self.revision = 0
        self._syncing = False
        self._pending = False
        self._play = None
        self.doc = None
        self._query_error = ""
        first = self._from_query(start, query)
        self._build_controls(first)
        self._build_views()
        self._show_first(start, first, baseline or start)

    def _show_first(self, start: Design, first: Design, baseline: Design):
        """Show ``first`` (the link's design) with a good design drawn: ``start``, or if that does not assemble
        either, the mechanism's own lengths at the same mode, speed and load. The page never starts blank."""
        self._show(start, baseline=baseline)
        if self.view is None:
            own = self.subject.start(assembly=start.assembly, speed_rev_s=start.speed_rev_s, load_N=start.load_N)
            self._show(own)
            self._show(start)
        if first != start:
            self._show(first)

    # ------------------------------------------------------------------ building
    def _build_controls(self, design: Design):
        self.fields = {}
        for n, name in enumerate(self.subject.length_names):
            value = design.lengths_mm[n]
            low, high = (round(value * f, 1) for f in LENGTH_SPAN)
            self.fields[name] = _field(name, f"{name} [mm]", value, max(low, 0.1), high, 0.1)
        lo, hi = model.speed_slider_range()
        self.fields["speed"] = _field("speed", "crank speed [rev/s]", design.speed_rev_s, lo, hi, 0.05)
        self.fields["load"] = _field("load", "stance load [N]", design.load_N, 0.0, LOAD_SLIDER_MAX_N, 0.5)
        for key, (slider, text, _) in self.fields.items():
            slider.on_change("value", self._guarded(self._on_slider, key))
            text.on_change("value", self._guarded(self._on_text, key))
        if self.subject.kind == "walker":
            self.fields["load"][0].disabled = self.fields["load"][1].disabled = True
            _say(self.fields["load"][2], "a walker's feet carry its weight (ground contact); no stance load")
        self.assembly = Select(
            title="assembly mode", value=design.assembly, options=list(self.subject.assemblies), name="assembly"
        )
        self.assembly.on_change("value", self._guarded(self._on_assembly, "assembly"))
        self.status = Div(text="", width=340, height=64, name="status", css_classes=["lw-status"])
        # a disabled field, not a Div: a Div's change lays out the whole page again, a field's does not
        self.total = TextInput(
            title="total wear [mm^3]",
            value="",
            disabled=True,
            width=160,
            name="total-wear",
            css_classes=["lw-total-wear"],
        )
        # the page's revision counter (set last in every answer) and query string: data, not a visible model
        self.state = ColumnDataSource({"revision": [0], "url": [""]}, name="state")
        self.state.js_on_change("data", CustomJS(args={"state": self.state}, code=_URL_JS))
        self.pin_button = Button(label="Pin as baseline (ghost)", width=170, name="pin")
        self.pin_button.on_click(self._guarded(self._on_pin, "pin", "plain"))
        self._build_export()

    def _build_export(self):
        self.export_format = Select(title="export", value="dxf", options=["dxf", "svg", "csv"], width=80)
        self.export_button = Button(label="Export", width=90, name="export", button_type="primary")
        self.export_message = Div(text="", width=300, height=36, name="export-message")
        self.download = ColumnDataSource({"name": [], "content": [], "mime": []}, name="download")
        self.download.js_on_change("data", CustomJS(args={"src": self.download}, code=_DOWNLOAD_JS))
        if export_function() is None:
            self.export_button.disabled = True
            _say(self.export_message, "export not available (linkwear.report.parts_files is not installed)")
        self.export_button.on_click(self._guarded(self._on_export, "export", "plain"))

    def _build_views(self):
        self.sources = {k: ColumnDataSource({"xs": [], "ys": []}) for k in ("bars", "ghost_bars", "path", "ghost_path")}
        self.sources["points"] = ColumnDataSource({"x": [], "y": []})
        self.sources["stance"] = ColumnDataSource({"x": [], "y": []})
        self.sources["wedge"] = ColumnDataSource({"x": [], "y": [], "start": [], "end": []})
        self.linkage = self._linkage_figure()
        self.forces, self.torque = self._cycle_figures()
        self.wear = self._wear_figure()
        self.metrics = self._metrics_figure()
        self.angle = Slider(title="crank angle [deg]", start=0, end=359, step=1, value=0, width=300, name="angle")
        self.angle.on_change("value", self._guarded(self._on_angle, "angle"))
        self.play = Toggle(label="Play", width=70, name="play")
        self.play.on_change("active", self._guarded(self._on_play, "play"))
        self.pareto = self._pareto_figure() if self.front is not None else None

    def _linkage_figure(self):
        p = figure(
            width=520,
            height=420,
            title="linkage: foot path (blue), stance (green), baseline (grey)",
            tools="pan,wheel_zoom,reset",
            name="linkage",
            x_range=Range1d(),
            y_range=Range1d(),
        )
        p.xaxis.axis_label, p.yaxis.axis_label = "x [mm]", "y [mm]"
        src = self.sources
        p.multi_line("xs", "ys", source=src["ghost_path"], color=GHOST, line_dash="dashed")
        p.multi_line("xs", "ys", source=src["ghost_bars"], color=GHOST, line_width=3, alpha=0.5)
        p.multi_line("xs", "ys", source=src["path"], color="#1f77b4")
        p.scatter("x", "y", source=src["stance"], size=3, color="#2ca02c")
        p.multi_line("xs", "ys", source=src["bars"], color="#333333", line_width=4)
        p.scatter("x", "y", source=src["points"], size=7, fill_color="white", line_color="#333333")
        p.add_glyph(
            src["wedge"],
            AnnularWedge(
                x="x",
                y="y",
                inner_radius=4,
                outer_radius=14,
                start_angle="start",
                end_angle="end",
                start_angle_units="deg",
                end_angle_units="deg",
                fill_color=FAIL,
                fill_alpha=0.5,
                line_color=FAIL,
            ),
        )
        self.fail_label = Label(
            x=8,
            y=8,
            x_units="screen",
            y_units="screen",
            text="",
            text_color=FAIL,
            text_font_size="12px",
            name="failure",
        )
        p.add_layout(self.fail_label)
        p.grid.visible = False  # grids and legends cost a repaint each; the title says what is what
        return p

    def _cycle_figures(self):
        title = "pin forces over the cycle" if self.subject.kind == "leg" else "each leg's largest pin force"
        fixed = {"x_range": Range1d(0, 360), "y_range": Range1d()}
        forces = figure(width=520, height=250, title=title, name="forces", tools="reset,pan", **fixed)
        forces.xaxis.axis_label, forces.yaxis.axis_label = "crank angle [deg]", "|F| [N]"
        fixed = {"x_range": Range1d(0, 360), "y_range": Range1d()}
        torque = figure(width=520, height=220, title="crank torque", name="torque", tools="reset,pan", **fixed)
        torque.xaxis.axis_label, torque.yaxis.axis_label = "crank angle [deg]", "torque [N m]"
        self.sources["forces"] = ColumnDataSource({"x": []})  # one column per pin: p0, p1, ... (_force_lines)
        self.sources["ghost_forces"] = ColumnDataSource({"x": []})
        self.sources["torque"] = ColumnDataSource({"x": [], "y": []})
        self.sources["ghost_torque"] = ColumnDataSource({"x": [], "y": []})
        self._n_force_lines = 0
        torque.line("x", "y", source=self.sources["ghost_torque"], color=GHOST, line_dash="dashed")
        torque.line("x", "y", source=self.sources["torque"], color="#d62728", line_width=2)
        self.cursors = [Span(location=0, dimension="height", line_color="#555555", line_dash="dotted") for _ in "ab"]
        self.fail_boxes = [BoxAnnotation(fill_color=FAIL, fill_alpha=0.15, visible=False) for _ in "abcd"]
        for n, p in enumerate((forces, torque)):
            p.xgrid.visible = False
            p.add_layout(self.cursors[n])
            p.add_layout(self.fail_boxes[2 * n])
            p.add_layout(self.fail_boxes[2 * n + 1])
        return forces, torque

    def _wear_figure(self):
        walker = self.subject.kind == "walker"
        title = "wear per pin [mm^3] (dashed: baseline)" + ("; leg after leg (hover: the pin)" if walker else "")
        p = figure(
            x_range=FactorRange(factors=[]),
            y_range=Range1d(),
            width=520,
            height=300,
            title=title,
            name="wear",
            tools="reset,hover",
            tooltips=[("pin", "@pin"), ("wear [mm^3]", "@wear{0.0000e+0}"), ("baseline", "@ghost{0.0000e+0}")],
        )
        self.sources["wear"] = ColumnDataSource({"pin": [], "wear": [], "ghost": []})
        p.vbar(
            x="pin",
            top="ghost",
            source=self.sources["wear"],
            width=0.8,
            fill_alpha=0,
            line_color=GHOST,
            line_dash="dashed",
        )
        p.vbar(x="pin", top="wear", source=self.sources["wear"], width=0.55, color="#ff7f0e")
        p.xaxis.major_label_orientation = math.pi / 3
        p.xaxis.major_label_text_font_size = "0px" if walker else "9px"  # a walker's 60 pins: hover names them
        p.grid.visible = False
        return p

    def _metrics_figure(self):
        """The gait metrics as text on a canvas (a change repaints it; a Div's would lay out the whole page)."""
        p = figure(width=440, height=230, x_range=(0, 3.2), y_range=(-0.2, 10.8), toolbar_location=None, name="metrics")
        p.axis.visible = p.grid.visible = False
        p.outline_line_color = None
        self.sources["metrics"] = ColumnDataSource(
            {"y": [], "name": [], "value": [], "ghost": []}, name="metrics-source"
        )
        style = {"source": self.sources["metrics"], "y": "y", "text_font_size": "12px", "text_baseline": "middle"}
        p.text(x=0.02, text="name", **style)
        p.text(x=2.2, text="value", text_align="right", text_font_style="bold", **style)
        p.text(x=3.15, text="ghost", text_align="right", text_color=GHOST, **style)
        head = {"y": [10], "name": ["metric"], "value": ["design"], "ghost": ["baseline"]}
        head_style = {"source": ColumnDataSource(head), "y": "y", "text_font_size": "12px", "text_font_style": "bold"}
        p.text(x=0.02, text="name", **head_style)
        p.text(x=2.2, text="value", text_align="right", **head_style)
        p.text(x=3.15, text="ghost", text_align="right", text_color=GHOST, **head_style)
        return p

    def _pareto_figure(self):
        front = self.front
        p = figure(width=420, height=340, title=f"Pareto front ({front.folder.name})", name="pareto", tools="tap,reset")
        p.xaxis.axis_label, p.yaxis.axis_label = front.x_name, front.y_name
        self.sources["pareto"] = ColumnDataSource(
            {"x": list(front.x), "y": list(front.y), "label": list(front.labels)}, name="pareto-source"
        )
        p.scatter(
            "x",
            "y",
            source=self.sources["pareto"],
            size=11,
            color="#9467bd",
            name="pareto-points",
            nonselection_alpha=0.35,
            selection_color=FAIL,
        )
        p.select_one(TapTool).mode = "replace"
        self.sources["pareto"].selected.on_change("indices", self._guarded(self._on_pareto, "pareto"))
        return p

    def layout(self):
        """The page's root layout."""
        controls = [Div(text=f"<b>linkwear explore</b>: {html.escape(self.subject.name)}", width=340)]
        controls += [self.total, self.status, self.assembly]
        for slider, text, message in self.fields.values():
            controls.append(column(row(slider, text), message, spacing=0))
        controls += [self.pin_button]
        controls += [
            row(self.export_format, column(Div(text="&nbsp;", height=10), self.export_button)),
            self.export_message,
        ]
        left = column(self.linkage, row(self.angle, self.play), self.metrics)
        right = column(self.forces, self.torque, self.wear)
        parts = [column(*controls, width=360), left, right]
        if self.pareto is not None:
            left.children.insert(0, self.pareto)
        return row(*parts)

    def attach(self, doc):
        """Add the layout to ``doc`` (a Bokeh document) and keep it for the timers."""
        self.doc = doc
        doc.title = f"linkwear explore: {self.subject.name}"
        doc.add_root(self.layout())
        doc.add_root(self.download)
        doc.add_root(self.state)
        doc.js_on_event("document_ready", CustomJS(args={"state": self.state}, code=_URL_JS))
        return doc

    # ------------------------------------------------------------------ callbacks
    def _guarded(self, function, key, kind: str = "change"):
        """``function`` as a Bokeh callback (``kind``: ``"change"`` (attr, old, new) or ``"plain"``, no arguments):
        a LinkwearError is the inline message of field ``key``; any other error a one-line message on the page
        and in the log, with no traceback."""

        def run(*args):
            if self._syncing:
                return
            try:
                function(key, *args)
            except LinkwearError as exc:
                self._message(key, str(exc))
            except Exception as exc:  # the server must stay up and quiet: one line, no traceback
                log.error("linkwear explore: %s: %s", exc.__class__.__name__, exc)
                self._message(key, f"internal error: {exc.__class__.__name__}: {exc}")

        if kind == "plain":
            return lambda: run()
        return lambda attr, old, new: run(attr, old, new)

    def _message(self, key, text: str):
        target = self.fields[key][2] if key in self.fields else self.status
        _say(target, html.escape(text))

    def _on_slider(self, key, attr, old, new):
        self._message(key, "")
        self._set_text(key, new)
        self._propose(self._with(key, float(new)))

    def _on_text(self, key, attr, old, new):
        value = self._parse(key, new)
        self._message(key, "")
        slider = self.fields[key][0]
        self._syncing = True
        try:
            slider.start, slider.end = min(slider.start, value), max(slider.end, value)
            slider.value = value
        finally:
            self._syncing = False
        self._propose(self._with(key, value))

    def _parse(self, key, text) -> float:
        if key == "speed":
            lo, hi = model.SPEED_RANGE_REV_S
            return model.parse_number("crank speed", text, low=lo, high=hi, unit="rev/s", open_low=False)
        if key == "load":
            return model.parse_number("load", text, low=0.0, high=MAX_LOAD_N, unit="N", open_low=False)
        return model.parse_number(f"length {key}", text, low=0.0)

    def _with(self, key, value: float) -> Design:
        if key == "speed":
            return self.design.replace(speed_rev_s=value)
        if key == "load":
            return self.design.replace(load_N=value)
        return self.design.with_length(self.subject.length_names.index(key), value)

    def _set_text(self, key, value):
        self._syncing = True
        try:
            self.fields[key][1].value = f"{float(value):g}"
        finally:
            self._syncing = False

    def _on_assembly(self, key, attr, old, new):
        self._message(key, "")
        self._propose(self.design.replace(assembly=new))

    def _propose(self, design: Design):
        """Take ``design`` as the current one; evaluate it on the next tick (changes that arrive before are merged)."""
        self.design = design
        if self.doc is None:
            self._update()
            return
        if not self._pending:
            self._pending = True
            self.doc.add_next_tick_callback(self._guarded(lambda _key: self._update(), "status", "plain"))

    def _update(self):
        self._pending = False
        self.doc.hold("combine")  # one message to the page for the whole update
        try:
            self._show(self.design)
        finally:
            self.doc.unhold()

    def _on_pin(self, key):
        if self.view is not None:
            self.baseline_view = self.view
            self._draw_ghost()
            self._draw_metrics()
            _say(self.status, "pinned this design as the baseline")

    def _on_angle(self, key, attr, old, new):
        self._draw_pose()
        self._bump()

    def _on_play(self, key, attr, old, new):
        if self.doc is None:
            return
        if new and self._play is None:
            self._play = self.doc.add_periodic_callback(self._guarded(self._step, "play", "plain"), PLAY_PERIOD_MS)
        elif not new and self._play is not None:
            self.doc.remove_periodic_callback(self._play)
            self._play = None

    def _step(self, key):
        self.angle.value = (int(self.angle.value) + PLAY_STEP_DEG) % 360

    def _on_pareto(self, key, attr, old, new):
        if not new:
            return
        index = int(new[0])
        lengths = self.front.lengths_mm[index]
        names = self.subject.length_names
        values = tuple(lengths.get(n, v) for n, v in zip(names, self.design.lengths_mm, strict=True))
        design = self.design.replace(lengths_mm=values)
        self._sync_fields(design)
        self._show(design)
        _say(self.status, f"loaded {html.escape(self.front.labels[index])} from the front")

    def _on_export(self, key):
        export = export_function()
        if export is None:
            raise InvalidInputError("export not available (linkwear.report.parts_files is not installed)")
        from .exporting import export_file

        name, data, mime = export_file(export, self.subject, self.view.design, self.export_format.value)
        self.download.data = {"name": [name], "content": [base64.b64encode(data).decode("ascii")], "mime": [mime]}
        _say(self.export_message, f"exported {html.escape(name)} ({len(data)} bytes)")

    # ------------------------------------------------------------------ showing
    def _from_query(self, start: Design, query) -> Design:
        if not query:
            return start
        try:
            return model.from_query(self.subject, start, query)
        except LinkwearError as exc:
            self._query_error = str(exc)
            return start

    def _sync_fields(self, design: Design):
        values = dict(zip(self.subject.length_names, design.lengths_mm, strict=True))
        values.update(speed=design.speed_rev_s, load=design.load_N)
        self._syncing = True
        try:
            for key, value in values.items():
                slider, text, message = self.fields[key]
                slider.start, slider.end = min(slider.start, value), max(slider.end, value)
                slider.value, text.value = value, f"{value:g}"
                if key != "load" or self.subject.kind != "walker":
                    message.text = ""
            self.assembly.value = design.assembly
        finally:
            self._syncing = False

    def _show(self, design: Design, baseline: Design | None = None):
        """Evaluate ``design`` and draw it, or, if it does not assemble, keep the last good one and say why."""
        self.design = design
        view = self.subject.view(design)
        if baseline is not None:
            self.baseline_view = view if baseline == design else self.subject.view(baseline)
        if view.ok:
            self.view = view
            self._clear_failure()
            self._draw_all()
            if baseline is not None:
                self._draw_ghost()
            _say(self.status, html.escape(self._query_error))
            self._query_error = ""
        else:
            self._draw_failure(view)
        self._bump(model.to_query(self.subject, design))

    def _bump(self, url: str | None = None):
        """Move the page's revision counter on (and set its query string): set last, so the page knows every
        change before it has arrived."""
        self.revision += 1
        self.state.data = {"revision": [self.revision], "url": [url if url is not None else self.state.data["url"][0]]}

    def _draw_all(self):
        """Draw the current design (the ghost is drawn only when the baseline changes: :meth:`_draw_ghost`)."""
        view = self.view
        from . import drawing

        self.sources["path"].data = drawing.foot_paths(view)
        self.sources["stance"].data = drawing.stance_points(view)
        self._force_lines(view.pin_force_N.shape[1])
        self.sources["forces"].data = drawing.cycle_columns(view)
        self.sources["torque"].data = {"x": view.theta_deg, "y": view.torque_Nm}
        self._draw_wear()
        self._draw_pose()
        self._draw_metrics()
        self._fit_ranges()
        self.total.value = view.total_wear_text

    def _fit_ranges(self):
        """Set the plots' ranges to the design and its ghost, changing them only when the data outgrow or shrink
        well inside them (:func:`~.drawing.fitted`)."""
        from . import drawing

        views = [v for v in (self.view, self.baseline_view) if v is not None and v.ok]
        force = max(float(np.nanmax(v.pin_force_N)) for v in views)
        low = min(float(np.nanmin(v.torque_Nm)) for v in views)
        high = max(float(np.nanmax(v.torque_Nm)) for v in views)
        wear = max(float(np.nanmax(v.wear_mm3)) for v in views)
        for rng, lo, hi in (
            (self.forces.y_range, 0.0, force),
            (self.torque.y_range, low, high),
            (self.wear.y_range, 0.0, wear),
        ):
            new = drawing.fitted((rng.start, rng.end), lo, hi)
            if new is not None:
                rng.start, rng.end = new
        x_lo, x_hi, y_lo, y_hi = drawing.extent(views)
        box = drawing.fitted((self.linkage.x_range.start, self.linkage.x_range.end), x_lo, x_hi, fill=0.5)
        if box is not None or drawing.fitted(
            (self.linkage.y_range.start, self.linkage.y_range.end), y_lo, y_hi, fill=0.5
        ):
            (xs, xe), (ys, ye) = drawing.square(x_lo - 10, x_hi + 10, y_lo - 10, y_hi + 10, LINKAGE_ASPECT)
            self.linkage.x_range.start, self.linkage.x_range.end = xs, xe
            self.linkage.y_range.start, self.linkage.y_range.end = ys, ye

    def _force_lines(self, n: int):
        """One line per pin on the force plot, and its ghost (a column each: cheaper to send and draw than a
        multi-line of ragged arrays)."""
        for k in range(self._n_force_lines, n):
            self.forces.line("x", f"p{k}", source=self.sources["ghost_forces"], color=GHOST, line_dash="dashed")
            self.forces.line("x", f"p{k}", source=self.sources["forces"], color=Category10_10[k % 10])
        self._n_force_lines = max(self._n_force_lines, n)

    def _draw_wear(self):
        view, ghost = self.view, self.baseline_view
        names = list(view.pin_names)
        if list(self.wear.x_range.factors) != names:
            self.wear.x_range.factors = names
        base = ghost.wear_mm3 if ghost is not None and ghost.ok else np.full(len(names), np.nan)
        self.sources["wear"].data = {"pin": names, "wear": view.wear_mm3, "ghost": base}

    def _draw_pose(self):
        from . import drawing

        if self.view is None:
            return
        k = drawing.angle_index(self.view, self.angle.value)
        self.sources["bars"].data = drawing.bars(self.view, k)
        self.sources["points"].data = drawing.points(self.view, k)
        ghost = self.baseline_view
        self.sources["ghost_bars"].data = drawing.bars(ghost, k) if ghost is not None and ghost.ok else _empty()
        for cursor in self.cursors:
            cursor.location = float(self.view.theta_deg[k])

    def _draw_ghost(self):
        from . import drawing

        ghost = self.baseline_view
        if ghost is None or not ghost.ok:
            return
        self.sources["ghost_path"].data = drawing.foot_paths(ghost)
        self._force_lines(ghost.pin_force_N.shape[1])
        self.sources["ghost_forces"].data = drawing.cycle_columns(ghost)
        self.sources["ghost_torque"].data = {"x": ghost.theta_deg, "y": ghost.torque_Nm}
        if self.view is not None:
            self._draw_wear()
            self._draw_pose()

    def _draw_metrics(self):
        from . import drawing

        self.sources["metrics"].data = drawing.metrics_columns(self.view, self.baseline_view)

    def _draw_failure(self, view: View):
        from . import drawing

        self.fail_label.text = drawing.short_failure(view)
        _say(
            self.status,
            f"<span style='color:{FAIL}'><b>does not assemble</b>: {html.escape(view.message)} "
            "The last good design stays drawn.</span>",
        )
        spans = drawing.failure_spans(view)
        for n, box in enumerate(self.fail_boxes):  # two per cycle plot: a range across 0 deg is two spans
            span = spans[n % 2] if n % 2 < len(spans) else None
            box.visible = span is not None
            if span is not None:
                box.left, box.right = span
        self.sources["wedge"].data = drawing.failure_wedges(self.view, view)

    def _clear_failure(self):
        self.fail_label.text = ""
        for box in self.fail_boxes:
            box.visible = False
        self.sources["wedge"].data = {"x": [], "y": [], "start": [], "end": []}


def _say(div, text_html: str):
    """Set a message Div: its text in a ``span.lw-text`` (which the tests read), or nothing."""
    div.text = f"<span class='lw-text'>{text_html}</span>" if text_html else ""


def _empty() -> dict:
    return {"xs": [], "ys": []}
