"""The layout a recording opens with: tracking, control, adaptation, Lyapunov and the 3D view."""

from __future__ import annotations

import rerun.blueprint as rrb


def blueprint(signal_names: tuple[str, ...]) -> rrb.Blueprint:
    tracking = rrb.Vertical(
        rrb.TimeSeriesView(origin="/tracking/position", name="y1 vs y_d"),
        rrb.TimeSeriesView(origin="/tracking/error", name="tracking error z1"),
        name="Tracking",
    )
    control = rrb.Vertical(
        rrb.TimeSeriesView(origin="/control", name="control voltage"),
        *([rrb.TimeSeriesView(origin="/backstepping/z", name="z1..z4")] if "z1" in signal_names else []),
        name="Control",
    )
    right = [rrb.Spatial3DView(origin="/world", name="carts")]
    if any(n.startswith("theta_hat_") for n in signal_names):
        right.append(rrb.TimeSeriesView(origin="/adaptation", name="theta_hat, true theta and bounds"))
    if "V4" in signal_names:
        right.append(rrb.TimeSeriesView(origin="/lyapunov", name="V4 and the Theorem 1 bound"))
    right.append(rrb.TextDocumentView(origin="/provenance", name="provenance"))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(tracking, control), rrb.Vertical(*right), column_shares=[3, 2]),
        collapse_panels=True,
    )
