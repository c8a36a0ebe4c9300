"""The benchmark's judgement, the same statistics for every controller, over all of its runs
(every case under soft and hard stiction): tracking share; median, 90th percentile and worst
RMS z1 and e_F; saturation and c_u; and pairwise wins with bootstrap intervals.

A run that does not track (limit cycle, divergence, or an error) keeps its RMS and e_F in the
percentiles where it has them, and counts as infinitely bad where it has none; in a pairwise
comparison it loses to a run that tracks, and two such runs tie. Scores compare RMS z1 + e_F of
the same case and stiction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fosc_mj.experiments.benchmark.jobs import Result

BOOTSTRAP_SAMPLES = 2000
BOOTSTRAP_SEED = 0
BASELINES = ("pid", "lqr", "adrc")  # what ARC's e_F target is measured against
C_U_LIMIT = 0.3  # everyone's effort limit, as in the tuning objective's constraint
# the targets the benchmark checks (docs/benchmark.md): share of runs that track, ARC's e_F ratio
TRACKING_SHARE_TARGET = 0.95
ARC_E_F_RATIO_TARGET = 0.5


@dataclass(frozen=True)
class Summary:
    controllers: tuple[str, ...]
    runs: int  # per controller: cases x stictions
    stats: dict  # controller -> statistic -> value
    wins: dict  # (a, b) -> (share of runs a beats b, bootstrap low, high)
    targets: dict  # name -> {"value": ..., "target": ..., "met": bool}

    def to_json(self) -> dict:
        """A JSON-able dict; a value without a finite number (a run that never tracked) is null."""
        wins = {f"{a} vs {b}": {"share": s, "low": lo, "high": hi} for (a, b), (s, lo, hi) in self.wins.items()}
        return _finite_or_null({"runs_per_controller": self.runs, "controllers": list(self.controllers),
                                "stats": self.stats, "wins": wins, "targets": self.targets})  # fmt: skip


def _finite_or_null(value):
    if isinstance(value, dict):
        return {k: _finite_or_null(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite_or_null(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _value(result: Result, key: str) -> float:
    value = result.metrics.get(key)
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else math.inf


def _score(result: Result) -> float:
    if not result.tracking:
        return math.inf
    return _value(result, "e_rms_m") + _value(result, "e_final_max_m")


def _percentile(values: list[float], q: float) -> float:
    """The q-th percentile (numpy's linear rule), +inf where that rank falls among the infinite."""
    array = np.sort(np.asarray(values, dtype=float))
    position = q / 100 * (len(array) - 1)
    low, high = math.floor(position), math.ceil(position)
    if math.isinf(array[high]):
        return math.inf
    return float(array[low] + (array[high] - array[low]) * (position - low))


def _stats(results: list[Result]) -> dict:
    out: dict = {"tracking_share": sum(r.tracking for r in results) / len(results)}
    for key, name in (("e_rms_m", "e_rms"), ("e_final_max_m", "e_final")):
        values = [_value(r, key) for r in results]
        out[f"{name}_median_m"] = _percentile(values, 50)
        out[f"{name}_p90_m"] = _percentile(values, 90)
        out[f"{name}_worst_m"] = max(values)
    for key in ("saturation_fraction", "c_u"):
        values = [_value(r, key) for r in results]
        out[f"{key}_median"] = _percentile(values, 50)
        out[f"{key}_max"] = max(values)
    return out


def _win_share(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per run: 1 where a scores lower, 0.5 on a tie (both infinite included), else 0."""
    return np.where(a < b, 1.0, np.where(a == b, 0.5, 0.0))


def summarize(results: list[Result], controllers: tuple[str, ...]) -> Summary:
    """The statistics of every controller and the pairwise wins, over the runs all of them have."""
    by = {(r.case, r.stiction, r.controller): r for r in results}
    runs = sorted({(r.case, r.stiction) for r in results})
    runs = [k for k in runs if all((*k, c) in by for c in controllers)]
    if not runs:
        raise ValueError("no run that every controller has")
    stats = {c: _stats([by[(*k, c)] for k in runs]) for c in controllers}
    scores = {c: np.array([_score(by[(*k, c)]) for k in runs]) for c in controllers}
    # the bootstrap resamples whole cases (a case's soft and hard runs are not independent draws)
    labels = sorted({case for case, _ in runs})
    case_of = np.array([labels.index(case) for case, _ in runs])
    runs_per_case = np.bincount(case_of, minlength=len(labels)).astype(float)
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    draws = rng.integers(0, len(labels), size=(BOOTSTRAP_SAMPLES, len(labels)))
    wins = {}
    for a in controllers:
        for b in controllers:
            if a == b:
                continue
            per_run = _win_share(scores[a], scores[b])
            per_case = np.bincount(case_of, weights=per_run, minlength=len(labels))
            boot = per_case[draws].sum(axis=1) / runs_per_case[draws].sum(axis=1)
            wins[(a, b)] = (float(per_run.mean()), float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5)))
    return Summary(tuple(controllers), len(runs), stats, wins, _targets(stats))


def _target(value: float, target: float, met: bool) -> dict:
    return {"value": value, "target": target, "met": bool(met)}


def _targets(stats: dict) -> dict:
    out = {
        f"{c} tracks in >= {TRACKING_SHARE_TARGET:.0%} of runs": _target(
            s["tracking_share"], TRACKING_SHARE_TARGET, s["tracking_share"] >= TRACKING_SHARE_TARGET
        )
        for c, s in stats.items()
    }
    if "arc" in stats:
        arc = stats["arc"]
        out["arc tracks in every run"] = _target(arc["tracking_share"], 1.0, arc["tracking_share"] == 1.0)
        peers = [c for c in BASELINES if c in stats]
        if peers:
            best = min(stats[c]["e_final_median_m"] for c in peers)
            mine = arc["e_final_median_m"]
            ratio = math.inf if math.isinf(mine) else mine / best if best > 0 else math.inf
            name = f"arc median e_F <= {ARC_E_F_RATIO_TARGET}x the best of {', '.join(peers)}"
            out[name] = _target(ratio, ARC_E_F_RATIO_TARGET, ratio <= ARC_E_F_RATIO_TARGET)
        out[f"arc c_u <= {C_U_LIMIT} in every run"] = _target(arc["c_u_max"], C_U_LIMIT, arc["c_u_max"] <= C_U_LIMIT)
    return out


def mm_text(value: float) -> str:
    """A length in m as mm, to 3 significant digits ("inf" for a run that did not finish)."""
    return "inf" if math.isinf(value) else f"{value * 1e3:.3g}"


def markdown(summary: Summary) -> str:
    """The per-controller table, the win matrix and the targets, as Markdown."""
    lines = [
        "| controller | tracks | RMS z1 median / p90 / worst (mm) | e_F median / p90 / worst (mm) "
        "| saturated median / max | c_u median / max |",
        "|---|---|---|---|---|---|",
    ]
    for c in summary.controllers:
        s = summary.stats[c]
        lines.append(
            f"| {c} | {s['tracking_share']:.1%} "
            f"| {mm_text(s['e_rms_median_m'])} / {mm_text(s['e_rms_p90_m'])} / {mm_text(s['e_rms_worst_m'])} "
            f"| {mm_text(s['e_final_median_m'])} / {mm_text(s['e_final_p90_m'])} / {mm_text(s['e_final_worst_m'])} "
            f"| {s['saturation_fraction_median']:.1%} / {s['saturation_fraction_max']:.1%} "
            f"| {s['c_u_median']:.3f} / {s['c_u_max']:.3f} |"
        )
    lines += ["", "share of runs the row's controller beats the column's (RMS z1 + e_F), 95 % bootstrap interval"
              " over the cases:", ""]  # fmt: skip
    lines.append("| | " + " | ".join(summary.controllers) + " |")
    lines.append("|---" * (len(summary.controllers) + 1) + "|")
    for a in summary.controllers:
        cells = []
        for b in summary.controllers:
            if a == b:
                cells.append("")
            else:
                share, low, high = summary.wins[(a, b)]
                cells.append(f"{share:.2f} [{low:.2f}, {high:.2f}]")
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    lines += ["", "| target | value | met |", "|---|---|---|"]
    for name, t in summary.targets.items():
        value = t["value"]
        shown = f"{value:.3f}" if math.isfinite(value) else "n/a" if math.isnan(value) else "inf"
        lines.append(f"| {name} | {shown} | {'yes' if t['met'] else '**no**'} |")
    return "\n".join(lines)
