"""Report figures with matplotlib: the paper's Fig. 2 (reference and y1; tracking error), Fig. 3
(control voltage) and the parameter estimates. Headless (Agg); reads buffers only."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fosc_mj import outputs
from fosc_mj.errors import ConfigError

THETA_LABELS = ("b1 [N s/m]", "Ff1 [N]", "Delta1n [N]", "b2 [N s/m]", "Ff2 [N]", "Delta2n [N]")
SIZE_IN = (9.0, 10.0)
DPI = 100
FORMATS = ("png", "pdf", "svg")


def plot(
    path: str | Path,
    t_s: np.ndarray,
    y_d_m: np.ndarray,
    y1_m: np.ndarray,
    u_v: np.ndarray,
    theta_hat: np.ndarray | None = None,
    *,
    title: str = "",
) -> Path:
    """Write the figure to `path` (PNG, 900 x 1000 px) and return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = 4 if theta_hat is not None and theta_hat.size else 3
    fig, axes = plt.subplots(rows, 1, figsize=SIZE_IN, dpi=DPI, sharex=True)
    ax = axes[0]
    ax.plot(t_s, 1e3 * y_d_m, color="0.45", lw=1.5, label="reference y_d")
    ax.plot(t_s, 1e3 * y1_m, color="tab:blue", lw=1.0, ls="--", label="free mass y1")
    ax.set_ylabel("position [mm]")
    ax.set_title("Fig. 2 (top): reference and free-mass position")
    ax.legend(loc="upper right")
    ax = axes[1]
    ax.plot(t_s, 1e3 * (y1_m - y_d_m), color="tab:red", lw=0.8)
    ax.set_ylabel("z1 = y1 - y_d [mm]")
    ax.set_title("Fig. 2 (bottom): tracking error")
    ax = axes[2]
    ax.plot(t_s, u_v, color="k", lw=0.8)
    ax.set_ylabel("u [V]")
    ax.set_title("Fig. 3: control voltage")
    if rows == 4:
        ax = axes[3]
        for i in range(theta_hat.shape[1]):
            ax.plot(t_s, theta_hat[:, i], lw=1.0, label=THETA_LABELS[i])
        ax.set_ylabel("theta_hat")
        ax.set_title("parameter estimates")
        ax.legend(loc="upper right", ncol=3, fontsize=8)
    axes[-1].set_xlabel("time [s]")
    for a in axes:
        a.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_comparison(path: str | Path, series: dict, *, title: str = "") -> Path:
    """Tracking error and voltage of several runs overlaid; `series` maps a name to (t, z1, u)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_e, ax_u) = plt.subplots(2, 1, figsize=(9.0, 7.0), dpi=DPI, sharex=True)
    for name, (t, e, u) in series.items():
        ax_e.plot(t, 1e3 * e, lw=0.9, label=name)
        ax_u.plot(t, u, lw=0.7, label=name)
    ax_e.set_ylabel("z1 = y1 - y_d [mm]")
    ax_e.set_title("tracking error")
    ax_e.legend(loc="upper right")
    ax_u.set_ylabel("u [V]")
    ax_u.set_xlabel("time [s]")
    ax_u.set_title("control voltage")
    for a in (ax_e, ax_u):
        a.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def _save(fig, path: str | Path) -> Path:
    """Write `fig` (PNG, or the format its suffix names: .pdf, .svg) whole under `path`, or a
    one-line error; free it either way."""
    import matplotlib.pyplot as plt

    path = Path(path)
    fmt = path.suffix.lower().lstrip(".") or "png"
    if fmt not in FORMATS:
        plt.close(fig)
        raise ConfigError(f"figure {str(path)!r} has an unknown type; allowed: a path ending in .png, .pdf or .svg")
    try:
        fig.tight_layout()
        with outputs.atomic(path, label="figure") as tmp:
            fig.savefig(tmp, format=fmt)
    finally:
        plt.close(fig)
    return path


def plot_panels(path: str | Path, panels: list, *, title: str = "", markers: bool = False) -> Path:
    """Stacked line plots: `panels` is a list of (title, ylabel, [(label, x, y), ...][, xlabel]);
    the x label defaults to time [s]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(panels), 1, figsize=(9.0, 2.6 * len(panels) + 0.8), dpi=DPI, squeeze=False)
    for ax, (panel_title, ylabel, lines, *rest) in zip(axes[:, 0], panels, strict=True):
        ax.set_xlabel(rest[0] if rest else "time [s]")
        for label, x, y in lines:
            ax.plot(x, y, "o-" if markers else "-", lw=1.0, ms=3, label=label)
        ax.set_title(panel_title)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if len(lines) > 1:
            ax.legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    return _save(fig, path)
