"""The layout a recording opens with: tracking, control, adaptation, Lyapunov, sensing and the 3D view.

The applied voltage (+-6 V) has its own panel, apart from ARC's model-compensation and robust
parts (ua, us: tens of volts); where a measurement stage ran, a sensing tab shows the true,
measured and estimated states and the errors in millimetres. A comparison's recording (several runs,
each under /<name>/) opens with `comparison_blueprint`."""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

THETA_VIEW = "theta_hat of every adaptive run and the true theta"


def blueprint(signal_names: tuple[str, ...], *, sensing: bool = False) -> rrb.Blueprint:
    tracking = rrb.Vertical(
        rrb.TimeSeriesView(origin="/tracking/position", name="y1 vs y_d"),
        rrb.TimeSeriesView(origin="/tracking/error", name="tracking error z1"),
        name="Tracking",
    )
    control = rrb.Vertical(
        rrb.TimeSeriesView(origin="/control/voltage", name="control voltage u"),
        *([rrb.TimeSeriesView(origin="/control/parts", name="ua, us")] if "ua" in signal_names else []),
        *([rrb.TimeSeriesView(origin="/backstepping/z", name="z1..z4")] if "z1" in signal_names else []),
        name="Control",
    )
    right = [rrb.Spatial3DView(origin="/world", name="carts")]
    if any(n.startswith("theta_hat_") for n in signal_names):
        right.append(rrb.TimeSeriesView(origin="/adaptation", name="theta_hat, true theta and bounds"))
    if "V4" in signal_names:
        right.append(rrb.TimeSeriesView(origin="/lyapunov", name="V4 and the Theorem 1 bound"))
    right.append(rrb.TextDocumentView(origin="/provenance", name="provenance"))
    main = rrb.Horizontal(rrb.Vertical(tracking, control), rrb.Vertical(*right), column_shares=[3, 2], name="Run")
    if not sensing:
        return rrb.Blueprint(main, collapse_panels=True)
    measured = rrb.Vertical(
        rrb.TimeSeriesView(origin="/sensing/position_error", name="measured and estimated - true position [mm]"),
        rrb.TimeSeriesView(origin="/sensing/velocity", name="true and estimated velocity [m/s]"),
        rrb.TimeSeriesView(origin="/sensing/velocity_error", name="estimated - true velocity [mm/s]"),
        name="Sensing",
    )
    return rrb.Blueprint(rrb.Tabs(main, measured), collapse_panels=True)


def comparison_blueprint(
    names: Sequence[str],
    *,
    adaptive: Sequence[str] = (),
    true_of: Sequence[str] = (),
    explanation: bool = False,
    extra_views: Sequence = (),
) -> rrb.Blueprint:
    """Every run's z1 and u on one view each, then (with `adaptive` runs, those whose theta_hat
    moves) one view of their estimates beside the true values of the runs `true_of` names (one
    per distinct plant), then each run's y1 against y_d in tabs; `explanation`: a demo's note first."""
    views = [
        rrb.TimeSeriesView(origin="/", contents=[f"/{n}/tracking/error" for n in names], name="z1, all"),
        rrb.TimeSeriesView(origin="/", contents=[f"/{n}/control/voltage" for n in names], name="voltage, all"),
        *extra_views,
    ]
    if adaptive:
        contents = [f"/{n}/adaptation/theta_hat" for n in adaptive] + [f"/{n}/adaptation/true" for n in true_of]
        views.append(rrb.TimeSeriesView(origin="/", contents=contents, name=THETA_VIEW))
    views.append(
        rrb.Tabs(*(rrb.TimeSeriesView(origin=f"/{n}/tracking/position", name=f"{n}: y1 vs y_d") for n in names))
    )
    if explanation:
        views.insert(0, rrb.TextDocumentView(origin="/explanation", name="what to look at"))
    return rrb.Blueprint(rrb.Vertical(*views), collapse_panels=True)
