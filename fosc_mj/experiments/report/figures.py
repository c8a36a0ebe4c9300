"""The figures some report tables also draw (`fosc-mj report --figures DIR`), apart from the tables."""

from __future__ import annotations

from fosc_mj.experiments.report.sensing import RESOLUTIONS_M
from fosc_mj.experiments.report.table import TESTBED
from fosc_mj.scenario.variants import STICTIONS


def resolution_figure(m: dict, path) -> object:
    """RMS z1, e_F and the cart-1 velocity error of the estimate against the resolution (log x)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fosc_mj import outputs

    x = [r * 1e6 for r in RESOLUTIONS_M]
    panels = [
        ("RMS z1 [mm]", "e_rms_m"),
        ("e_F [mm]", "e_final_max_m"),
        ("v_est error, cart 1 [mm/s]", "v_est_rms_cart1_m_per_s"),
    ]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8.0, 8.0), dpi=100, sharex=True)
    for ax, (ylabel, key) in zip(axes, panels, strict=True):
        for p in STICTIONS:
            ax.plot(x, [getattr(m[r, p], key) * 1e3 for r in RESOLUTIONS_M], "o-", ms=4, lw=1.0, label=f"{p} stiction")
        ax.set_xscale("log")
        ax.set_ylabel(ylabel, fontsize=9)
        ax.set_ylim(bottom=0)
        ax.grid(True, which="both", alpha=0.3)
        ax.axvline(TESTBED.sensing.resolution_m(1) * 1e6, color="grey", ls=":", lw=1.0)
        ax.legend(loc="upper left", fontsize=8)
    axes[-1].set_xlabel("encoder resolution [um per count], both carts (dotted: the testbed's)")
    fig.suptitle("ARC on testbed against the encoder resolution (fosc-mj report resolution)")
    fig.tight_layout()
    try:
        with outputs.atomic(path, label="figure") as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)
    return path
