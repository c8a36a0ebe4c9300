"""The lab's Bokeh document: knobs on the left; z1 (mm), u (V) and theta_hat of every run side by
side; a table of each run's metrics; the chosen demo's note; a link to the runs' recording.

Every change of a knob runs the chosen runs again in this process (the compiled loop: a 5 s run
takes some tens of milliseconds) on the lab's runs thread (`runner`), then redraws. A slider runs
them when it is let go (`value_throttled`), not at every pixel of a drag; changes that come while
the runs are under way run once, with the latest knobs. Nothing runs before the page's websocket
has connected (Bokeh's DocumentReady): a bare GET of the page costs no simulation. A bad value is
the CLI's one-line message, shown above the plots; the plots keep the last good runs.
"""

from __future__ import annotations

import html
import secrets
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from bokeh.core.validation import silence
from bokeh.core.validation.warnings import MISSING_RENDERERS
from bokeh.document import Document
from bokeh.events import DocumentReady
from bokeh.layouts import column, row
from bokeh.models import (
    CheckboxGroup,
    ColumnDataSource,
    CustomJSTickFormatter,
    Div,
    Select,
    Slider,
    TextInput,
)
from bokeh.plotting import figure

from fosc_mj.catalog.controllers import CONTROLLERS
from fosc_mj.errors import FoscError
from fosc_mj.scenario import SCENARIOS, resolve
from fosc_mj.teaching.demos import DEMOS  # the package registers every demo
from fosc_mj.teaching.lab import knobs
from fosc_mj.teaching.lab.runner import Runner
from fosc_mj.teaching.measures import MM
from fosc_mj.theta import THETA_NAMES
from fosc_mj.viz.palette import THETA, hex_color, run_colors

NONE = "(none)"
MAX_POINTS = 4000  # per line: a 60 s run at 1 ms is 60,000 samples, more than a screen shows
_GAIN_SHOWN = "return (base * Math.pow(10, tick)).toPrecision(3)"  # a gain slider shows the gain, not its log10
_FACTOR_SHOWN = "return 'x ' + Math.pow(10, tick).toPrecision(3)"  # a tuple's slider: the factor on all of it


silence(MISSING_RENDERERS, True)  # the estimates panel is empty while no chosen controller adapts


def _decimated(values: np.ndarray) -> np.ndarray:
    step = max(1, len(values) // MAX_POINTS)
    return values[::step]


@dataclass(frozen=True)
class _Ran:
    """What the runs thread hands back: the outcome of `choice` and its wall time, or the error line."""

    choice: knobs.Choice
    outcome: knobs.Outcome | None = None
    seconds: float = 0.0
    error: str | None = None


def _ran(choice: knobs.Choice) -> _Ran:
    start = time.perf_counter()
    try:
        outcome = knobs.runs_of(choice)
    except FoscError as exc:
        return _Ran(choice, error=f"fosc-mj: error: {exc}")
    except Exception as exc:  # a fault of the page's own: one line here, the traceback in the terminal
        traceback.print_exc()
        return _Ran(choice, error=f"fosc-mj: error: these knobs could not be run ({type(exc).__name__}: {exc})"[:299])
    return _Ran(choice, outcome, time.perf_counter() - start)


class LabPage:
    """One browser tab's page. `recording_url` is where its Download link points (`server` writes
    the last runs' recording when it is followed); `runner` runs its knobs' runs and
    `schedule(callback)` brings their outcome back to the page's document (Bokeh's
    `add_next_tick_callback`, the one Document method other threads may call)."""

    def __init__(self, recording_url: str, runner: Runner, schedule: Callable[[Callable[[], None]], object],
                 key: str = "") -> None:  # fmt: skip
        self.recording_url = recording_url
        self.key = key or secrets.token_hex(16)
        self._runner, self._schedule = runner, schedule
        self.closed = False  # set when its session ends: a run still under way then is not drawn
        self.outcome: knobs.Outcome | None = None
        self.updates = 0
        self._quiet = False  # set while the page moves its own knobs
        self.demo = Select(title="demo (its runs and note)", value=NONE, options=[NONE, *DEMOS])
        self.scenario = Select(title="scenario", value="paper", options=list(SCENARIOS))
        self.controllers = CheckboxGroup(labels=list(CONTROLLERS), active=[list(CONTROLLERS).index("arc"),
                                                                           list(CONTROLLERS).index("pid")])  # fmt: skip
        self.gains_of = Select(title="gains of", value="arc", options=["arc", "pid"])
        # a scrolling box: ARC has some twenty gains
        self.gain_sliders = column(width=290, height=330, styles={"overflow-y": "auto"})
        self.effect = Select(title="effect", value=NONE, options=[NONE, *knobs.effect_knobs()])
        self.effect_parameter = Select(title="its parameter", value=NONE, options=[NONE], visible=False)
        self.effect_value = Slider(title="magnitude", start=0.0, end=1.0, value=0.5, step=0.01, visible=False)
        self.duration = Slider(title="duration (s)", start=0.5, end=20.0, value=5.0, step=0.5)
        self.settings = TextInput(title="more --set assignments, comma-separated",
                                  placeholder="reference.distance_m=0.02")  # fmt: skip
        self.message = Div(text="", css_classes=["lab-message"], width=900)
        self.metrics = Div(text="", css_classes=["lab-metrics"], width=900)
        self.note = Div(text="", css_classes=["lab-note"], width=900)
        self.download = Div(text="", css_classes=["lab-download"])
        self.z1 = figure(title="tracking error z1 (mm)", width=420, height=300, x_axis_label="t (s)")
        self.u = figure(title="voltage u (V)", width=420, height=300, x_axis_label="t (s)", x_range=self.z1.x_range)
        self.theta = figure(title="estimates theta_hat", width=420, height=300, x_axis_label="t (s)",
                            x_range=self.z1.x_range)  # fmt: skip
        self._rebuild_gain_sliders()
        self._wire()
        knob_column = column(self.demo, self.scenario, self.controllers, self.gains_of, self.gain_sliders,
                             self.effect, self.effect_parameter, self.effect_value, self.duration, self.settings,
                             width=300)  # fmt: skip
        plots = column(self.message, row(self.z1, self.u, self.theta), self.metrics, self.download, self.note)
        self.layout = row(knob_column, plots)

    # --- knobs ------------------------------------------------------------------------------
    def _wire(self) -> None:
        for widget in (self.effect_parameter, self.settings):
            widget.on_change("value", self._changed)
        for widget in (self.demo, self.scenario):  # another scenario: its gains under the sliders
            widget.on_change("value", self._scenario_changed)
        self.controllers.on_change("active", self._controllers_changed)
        self.gains_of.on_change("value", self._gains_of_changed)
        self.effect.on_change("value", self._effect_changed)
        for slider in (self.effect_value, self.duration):
            slider.on_change("value_throttled", self._changed)

    def chosen_controllers(self) -> tuple[str, ...]:
        names = list(CONTROLLERS)
        return tuple(names[i] for i in sorted(self.controllers.active))

    def _controllers_changed(self, attribute, old, new) -> None:
        chosen = self.chosen_controllers()
        self.gains_of.options = list(chosen) or [NONE]
        if self.gains_of.value not in chosen:
            self.gains_of.value = chosen[0] if chosen else NONE  # rebuilds the sliders
        self.update()

    def _scenario_changed(self, attribute, old, new) -> None:
        self._rebuild_gain_sliders()
        self.update()

    def _gains_of_changed(self, attribute, old, new) -> None:
        self._rebuild_gain_sliders()

    def _rebuild_gain_sliders(self) -> None:
        controller = self.gains_of.value
        sliders = []
        if controller in CONTROLLERS:
            for key, value in knobs.gain_knobs(resolve(self.scenario.value), controller).items():
                shown = _FACTOR_SHOWN if isinstance(value, tuple) else _GAIN_SHOWN
                formatter = CustomJSTickFormatter(args={"base": 1.0 if isinstance(value, tuple) else value}, code=shown)
                slider = Slider(title=f"{controller}.{key}", start=-knobs.GAIN_DECADES, end=knobs.GAIN_DECADES,
                                value=0.0, step=0.05, format=formatter, name=f"gain:{controller}:{key}")  # fmt: skip
                slider.on_change("value_throttled", self._changed)
                sliders.append(slider)
        self.gain_sliders.children = sliders

    def _effect_changed(self, attribute, old, new) -> None:
        parameters = knobs.effect_knobs().get(self.effect.value, {})
        shown = bool(parameters)
        self.effect_parameter.visible = self.effect_value.visible = shown
        if shown:
            key = next(iter(parameters))
            self._set_effect_range(parameters[key])  # before the parameter moves: no run on the old range
            self._quiet = True
            try:
                self.effect_parameter.options = list(parameters)
                self.effect_parameter.value = key
            finally:
                self._quiet = False
        self.update()

    def _set_effect_range(self, parameter: tuple[float, float, float, str]) -> None:
        default, low, high, unit = parameter
        self.effect_value.update(start=low, end=high, value=default, step=(high - low) / 200 or 1.0,
                                 title=f"magnitude ({unit})" if unit else "magnitude")  # fmt: skip

    def _changed(self, attribute, old, new) -> None:
        if self._quiet:
            return
        if attribute == "value" and self.effect.value != NONE:  # a new parameter of the same effect
            parameters = knobs.effect_knobs().get(self.effect.value, {})
            if self.effect_parameter.value in parameters and old in parameters and old != new:
                self._set_effect_range(parameters[self.effect_parameter.value])
        self.update()

    def choice(self) -> knobs.Choice:
        gains = {}
        for slider in self.gain_sliders.children:
            _, controller, key = slider.name.split(":")
            gains[(controller, key)] = float(slider.value)
        effect = None
        if self.effect.value != NONE and self.effect_parameter.value != NONE:
            effect = (self.effect.value, self.effect_parameter.value, float(self.effect_value.value))
        settings = knobs.split_settings(self.settings.value)
        return knobs.Choice(
            scenario=self.scenario.value,
            controllers=self.chosen_controllers(),
            demo=None if self.demo.value == NONE else self.demo.value,
            duration_s=float(self.duration.value),
            gain_log10=gains,
            effect=effect,
            settings=settings,
        )

    # --- runs and drawing ---------------------------------------------------------------------
    def update(self) -> None:
        """Run the knobs as they are now, on the runs thread; the page redraws when they are done."""
        choice = self.choice()  # read here, on the document's own thread
        self.message.text = '<span class="lab-running">running ...</span>'
        self._runner.submit(self.key, lambda: _ran(choice), self._done)

    def _done(self, ran: _Ran) -> None:  # on the runs thread
        if not self.closed:
            self._schedule(lambda: self._show(ran))

    def _show(self, ran: _Ran) -> None:
        if ran.error is not None:
            self.message.text = f'<span style="color:#b00">{html.escape(ran.error)}</span>'
            return
        outcome = ran.outcome
        self.outcome = outcome
        self.updates += 1
        runs = f"{len(outcome.runs)} run(s) of {ran.choice.duration_s:g} s in {ran.seconds:.2f} s"
        self.message.text = html.escape(runs)
        self._draw(outcome, run_colors(outcome.runs))
        self.metrics.text = _metrics_table(outcome)
        note = outcome.note
        self.note.text = "" if note is None else f'<pre style="white-space:pre-wrap">{html.escape(note)}</pre>'
        self.download.text = (f'<a href="{self.recording_url}?v={self.updates}" download="fosc-mj-lab.rrd">'
                              "download these runs as a Rerun recording (.rrd)</a>")  # fmt: skip

    def _draw(self, outcome: knobs.Outcome, colors: dict) -> None:
        for fig in (self.z1, self.u, self.theta):
            fig.renderers = []
            if fig.legend:
                fig.legend.items = []
        estimating = None
        for label, run in outcome.runs.items():
            s = knobs.series(run)
            color = hex_color(colors[label])
            t = _decimated(s["t_s"])
            self.z1.line(t, _decimated(s["z1_mm"]), color=color, line_width=2, legend_label=label)
            self.u.line(t, _decimated(s["u_v"]), color=color, line_width=2, legend_label=label)
            if estimating is None and any(k.startswith("theta_hat_") and np.ptp(v) > 0 for k, v in s.items()):
                estimating = label
                for i, name in enumerate(THETA_NAMES):
                    values = s.get(f"theta_hat_{name}")
                    if values is not None:
                        source = ColumnDataSource({"t": t, "v": _decimated(values)})
                        self.theta.line("t", "v", source=source, color=hex_color(THETA[i]), line_width=2,
                                        legend_label=name)  # fmt: skip
        self.theta.title.text = f"estimates theta_hat of {estimating}" if estimating else "estimates: none adapts"
        for fig in (self.z1, self.u, self.theta):
            if fig.legend:
                fig.legend.location = "top_right"
                fig.legend.click_policy = "hide"


def _metrics_table(outcome: knobs.Outcome) -> str:
    head = "<tr><th>run</th><th>outcome</th><th>RMS z1 (mm)</th><th>e_F (mm)</th><th>saturated (%)</th></tr>"
    rows = []
    for label, run in outcome.runs.items():
        m = run.metrics
        rows.append(
            f'<tr data-run="{html.escape(label)}"><td>{html.escape(label)}</td><td>{html.escape(m.outcome)}</td>'
            f'<td class="rms">{m.e_rms_m * MM:.4f}</td><td>{m.e_final_max_m * MM:.4f}</td>'
            f"<td>{100 * m.saturation_fraction:.1f}</td></tr>"
        )
    return f'<table cellpadding="4">{head}{"".join(rows)}</table>'


def make_document(
    pages: dict[str, LabPage], runner: Runner, recording_url: Callable[[str], str], dropped: Callable[[str], None]
) -> Callable[[Document], None]:
    """Bokeh's document callback: a `LabPage` per session, kept in `pages` under a key of its own
    (random, made here: never a name a client chose) until the session ends, then `dropped(key)`.
    Its first runs start once the browser has the page (DocumentReady, over the websocket)."""

    def build(doc: Document) -> None:
        key = secrets.token_hex(16)
        page = LabPage(recording_url(key), runner, doc.add_next_tick_callback, key)
        pages[key] = page
        doc.title = "fosc-mj lab"
        doc.add_root(page.layout)
        doc.on_event(DocumentReady, lambda event: page.update())

        def destroyed(context) -> None:
            page.closed = True
            pages.pop(key, None)
            runner.cancel(key)
            dropped(key)

        doc.on_session_destroyed(destroyed)

    return build
