"""The layout a recording opens with: tracking, control, adaptation, Lyapunov, sensing and the 3D view.

The applied voltage (+-6 V) has its own panel, apart from ARC's model-compensation and robust
parts (ua, us: tens of volts); where a measurement stage ran, a sensing tab shows the true,
measured and estimated states and the errors in millimetres."""

from __future__ import annotations

import rerun.blueprint as rrb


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
