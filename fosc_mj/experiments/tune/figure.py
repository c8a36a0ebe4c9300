"""The optimisation history of a study as a figure (matplotlib): each trial's score and the best so far."""

from __future__ import annotations

from pathlib import Path

from fosc_mj import outputs


def plot_history(path: str | Path, trials: list, *, title: str, objective: str) -> Path:
    """Feasible trials as dots (mm, log scale), infeasible ones as crosses along the top, the best
    feasible score so far as a step line, trial 0 (the shipped gains) ringed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    feasible = [(t.number, t.value * 1e3) for t in trials if t.user_attrs.get("feasible")]
    infeasible = [t.number for t in trials if not t.user_attrs.get("feasible")]
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    if feasible:
        numbers, values = zip(*feasible, strict=True)
        ax.plot(numbers, values, "o", ms=3.5, color="tab:blue", alpha=0.7, label="feasible trial")
        best, steps = float("inf"), []
        for number, value in sorted(feasible):
            best = min(best, value)
            steps.append((number, best))
        last = max(t.number for t in trials)
        xs, ys = zip(*steps, strict=True)
        ax.step([*xs, last], [*ys, ys[-1]], where="post", color="tab:red", label="best so far")
        ax.set_yscale("log")
        top = max(values)
    else:
        top = 1.0
    if infeasible:
        ax.plot(infeasible, [top * 1.15] * len(infeasible), "x", ms=4, color="0.5", label="infeasible (penalised)")
    shipped = [t for t in trials if t.user_attrs.get("shipped")]
    if shipped and shipped[0].user_attrs.get("feasible"):
        ax.plot([shipped[0].number], [shipped[0].value * 1e3], "o", ms=9, mfc="none", color="k", label="shipped gains")
    ax.set_xlabel("trial")
    ax.set_ylabel(f"{objective} (mm)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="center right", fontsize=8)
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".") or "png"
    try:
        with outputs.atomic(path, label="figure") as tmp:
            fig.savefig(tmp, format=fmt, dpi=120)
    finally:
        plt.close(fig)
    return path
