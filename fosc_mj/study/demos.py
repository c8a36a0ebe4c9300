"""Teaching demos: `fosc-mj demo NAME` runs headless and writes runs/demo_NAME.rrd (with a text
document saying what to look at) and runs/demo_NAME.png. `fosc-mj demo --list` lists them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fosc_mj.errors import unknown_name
from fosc_mj.plant.builder import build_plant
from fosc_mj.plant.model import EngineOptions
from fosc_mj.study import compare
from fosc_mj.study.runner import Run, run_scenario
from fosc_mj.study.scenario import SCENARIOS, Scenario


@dataclass(frozen=True)
class Demo:
    name: str
    summary: str
    explanation: str
    build: Callable[[float | None, Callable | None], tuple[dict[str, Run], list]]


@dataclass(frozen=True)
class DemoOutput:
    recording: Path
    figure: Path
    runs: dict[str, Run]


MM = 1e3


def _paper(duration_s: float | None) -> Scenario:
    s = SCENARIOS["paper"]
    return s.replace(duration_s=duration_s) if duration_s else s


def _why_adapt(duration_s, progress):
    s = _paper(duration_s)
    runs = {name: run_scenario(s, name, progress=progress) for name in ("arc", "drc")}
    arc = runs["arc"].result
    theta = arc.signals[:, -6:]
    panels = [
        ("tracking error", "z1 [mm]", [(n, r.result.t_s, MM * r.result.tracking_error_m) for n, r in runs.items()]),
        (
            "ARC's estimates (DRC keeps them at 0)",
            "theta_hat",
            [
                (label, arc.t_s, theta[:, i])
                for i, label in enumerate(("b1", "Ff1 [N]", "Delta1n [N]", "b2", "Ff2 [N]", "Delta2n [N]"))
            ],
        ),
    ]
    return runs, panels


def _backstepping(duration_s, progress):
    s = _paper(duration_s)
    run = run_scenario(s, "arc", progress=progress)
    r = run.result
    panels = [
        ("errors of the three steps", "z", [(n, r.t_s, r.signal(n)) for n in ("z1", "z2", "z3", "z4")]),
        (
            "step 1's virtual control alpha2 and the state x3 it commands",
            "[m]",
            [("alpha2", r.t_s, r.signal("alpha2")), ("x3 = y2", r.t_s, r.x[:, 2])],
        ),
        (
            "step 2's virtual control alpha3 and the state x4 it commands",
            "[m/s]",
            [("alpha3", r.t_s, r.signal("alpha3")), ("x4 = y2'", r.t_s, r.x[:, 3])],
        ),
    ]
    return {"arc": run}, panels


def _friction(duration_s, progress):
    s = _paper(duration_s)
    runs = {
        "soft": run_scenario(s, "arc", progress=progress),
        "hard": run_scenario(s.replace(engine=EngineOptions(noslip_iterations=1)), "arc", progress=progress),
    }
    width = s.arc.friction_sign_width_m_per_s
    v = np.linspace(-5 * width, 5 * width, 401)
    panels = [
        (
            "the controller's smooth sign S_f(v) = tanh(v / width) against sign(v)",
            "friction / Ff",
            [("S_f", v * MM, np.tanh(v / width)), ("sign", v * MM, np.sign(v))],
            "velocity [mm/s]",
        ),
        (
            "ARC's tracking error on MuJoCo's soft frictionloss and on hard stiction",
            "z1 [mm]",
            [(n, r.result.t_s, MM * r.result.tracking_error_m) for n, r in runs.items()],
        ),
    ]
    return runs, panels


def _unmatched(duration_s, progress):
    s = _paper(duration_s).replace(plant=SCENARIOS["paper"].plant.with_overrides(disturbance_cart1_n=0.5))
    runs = {name: run_scenario(s, name, progress=progress) for name in ("arc", "drc", "lqr")}
    arc = runs["arc"].result
    panels = [
        (
            "tracking error with a 0.5 N constant force on cart 1 (not in the input channel)",
            "z1 [mm]",
            [(n, r.result.t_s, MM * r.result.tracking_error_m) for n, r in runs.items()],
        ),
        (
            "ARC's estimate of Delta_1n (true value 0.5 N)",
            "[N]",
            [("Delta1n", arc.t_s, arc.signal("theta_hat_Delta1n"))],
        ),
    ]
    return runs, panels


def _robustness(duration_s, progress):
    s = _paper(duration_s).replace(engine=EngineOptions(noslip_iterations=1))
    factors = (1.0, 1.5, 2.0, 2.5, 3.0)
    runs = {}
    for f in factors:
        p = s.plant.with_overrides(
            coulomb_cart1_n=s.plant.coulomb_cart1_n * f, coulomb_cart2_n=s.plant.coulomb_cart2_n * f
        )
        runs[f"friction_x{f:g}"] = run_scenario(s.replace(plant=p), "arc", progress=progress)
    e_f = [MM * runs[f"friction_x{f:g}"].metrics["e_final_max_m"] for f in factors]
    panels = [
        (
            "ARC's tracking error as the Coulomb friction grows (hard stiction)",
            "z1 [mm]",
            [(n, r.result.t_s, MM * r.result.tracking_error_m) for n, r in runs.items()],
        ),
        (
            "final error e_F against the friction factor",
            "e_F [mm]",
            [
                ("e_F", np.array(factors), np.array(e_f)),
                ("2 x nominal", np.array(factors), np.full(len(factors), 2 * e_f[0])),
            ],
            "friction factor",
        ),
    ]
    return runs, panels


DEMOS = {
    d.name: d
    for d in (
        Demo(
            "why_adapt",
            "ARC against DRC (the same controller, not adapting) on the paper's experiment",
            "# Why adapt?\n\nBoth runs use the same backstepping controller. DRC keeps theta_hat at its initial "
            "zeros; ARC adapts it. Compare z1 of the two runs: ARC's error shrinks from move to move while "
            "DRC's stays at millimetres. In the estimates, Ff1 climbs to the true Coulomb level (1.03 N) "
            "and b2 to 3 N s/m within a few moves.",
            _why_adapt,
        ),
        Demo(
            "backstepping",
            "z1..z4 and the virtual controls alpha2, alpha3 against x3, x4",
            "# Backstepping, step by step\n\nStep 1 treats the forced cart's position x3 as a control and "
            "designs alpha2 for it; step 2 treats x4 as a control for z3 = x3 - alpha2 and designs alpha3; "
            "step 3 designs the voltage u for z4 = x4 - alpha3. Look at /arc/backstepping: x3 follows "
            "alpha2 and x4 follows alpha3 closely, so z3 and z4 stay small, and z1 follows.",
            _backstepping,
        ),
        Demo(
            "friction",
            "the smooth sign S_f against the engine's dry friction; soft against hard stiction",
            "# Friction\n\nThe design model replaces sign(v) by a smooth S_f(v) (the figure). MuJoCo's "
            "frictionloss is a constraint: exactly Ff sign(v) while sliding, and a stuck cart either "
            "creeps (soft, the default) or truly sticks (noslip_iterations >= 1). Compare the two runs' "
            "z1: the hard plant's errors at each breakaway are a little larger, and neither falls into "
            "a saturation limit cycle.",
            _friction,
        ),
        Demo(
            "unmatched",
            "a disturbance on cart 1, which the motor does not act on directly",
            "# Unmatched uncertainty\n\nA constant 0.5 N pushes the free cart; the motor acts on the other "
            "one, through the spring. ARC estimates it as Delta_1n (theta_hat_3) and compensates it in step "
            "1; DRC keeps its estimate at zero and LQR has only its integrator. Compare z1 of the three.",
            _unmatched,
        ),
        Demo(
            "robustness",
            "Coulomb friction turned up (hard stiction) until ARC's final error doubles and more",
            "# Robustness\n\nThe friction of both carts is multiplied by 1 to 3 while ARC's bounds and "
            "gains stay the same. Between 1.5x and 2x the final error e_F doubles; beyond 2.5x ARC leaves "
            "its precision regime. The second panel of the figure shows e_F against the factor.",
            _robustness,
        ),
    )
}


def run_demo(name: str, *, out_dir: str | Path = "runs", duration_s: float | None = None, progress=None) -> DemoOutput:
    if name not in DEMOS:
        raise unknown_name("demo", name, DEMOS)
    demo = DEMOS[name]
    runs, panels = demo.build(duration_s, progress)
    out = Path(out_dir)
    rrd = compare.save_recording(runs, out / f"demo_{name}.rrd", explanation=demo.explanation)
    from fosc_mj.viz import figures

    png = figures.plot_panels(out / f"demo_{name}.png", panels, title=f"demo: {name}")
    return DemoOutput(rrd, png, runs)


def summary_lines(output: DemoOutput) -> list[str]:
    lines = []
    for label, run in output.runs.items():
        m = run.metrics
        e_f = m["e_final_max_m"] * MM
        lines.append(
            f"{label:14s} RMS z1 {m['e_rms_m'] * MM:.4f} mm, e_F {e_f:.4f} mm"
            + (" (diverged)" if m["diverged"] else "")
        )
    return lines


class PassiveViewer:
    """MuJoCo's passive viewer replaying each run as it is computed (a display is needed).

    It shows its own copy of the scenario's model (built as `fosc-mj run` builds it, every model
    effect included; default: the paper's experiment, the demos' base), posed from the buffers
    every 0.1 s of simulated time and paced to real time; it never touches the simulated MjData."""

    def __init__(self, scenario: Scenario | None = None):
        import os

        from fosc_mj.errors import ConfigError

        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ConfigError("--viewer needs a display (DISPLAY is not set); run the demo without it for headless use")
        import mujoco
        import mujoco.viewer

        self._mujoco = mujoco
        plant = build_plant(scenario or SCENARIOS["paper"])
        self.model, self.data = plant.model, plant.data
        self._q1, _, self._q2, _ = plant.state_index
        self.viewer = mujoco.viewer.launch_passive(self.model, self.data)
        self._wall0 = None

    def __call__(self, result, rows: int) -> None:
        import time

        if self._wall0 is None or rows <= 100:
            self._wall0 = time.perf_counter() - rows * result.control_period_s
        self.data.qpos[self._q1] = result.x[rows - 1, 0]
        self.data.qpos[self._q2] = result.x[rows - 1, 2]
        self._mujoco.mj_kinematics(self.model, self.data)
        self.viewer.sync()
        lag = rows * result.control_period_s - (time.perf_counter() - self._wall0)
        if lag > 0:
            time.sleep(lag)
