"""Fit the plant to logs by multiple shooting over the project's own MJCF.

The log is cut into windows of `window_s`. Each window is simulated from its own initial state
(positions and velocities, free in the fit, started from the counts and their central
difference), with the logged voltage, by `mujoco.rollout` over the compiled model of the twin
(the base scenario's MJCF with the candidate plant, soft or hard stiction). The carts float, so a
single open-loop replay of a whole log drifts; short windows keep every residual local.

Residuals are in counts: the twin's position times the encoder's counts per metre, minus the
logged count. A count is the position rounded to the grid, so a perfect twin leaves the
quantisation's own error, uniform over one count (RMS 0.29 counts).

Levenberg-Marquardt on the log-parameters with a forward-difference Jacobian (one rollout batch
for all windows and all perturbations). The windows' states enter each window's residuals only,
so the normal equations are reduced to the plant's parameters by the Schur complement of those
4 x 4 blocks. Intervals: the cluster-robust (sandwich) covariance of the reduced problem with
windows as the clusters, since residuals within a window are correlated (quantisation and
stiction last many samples), then a 95 % normal interval on each log-parameter.
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

from fosc_mj.errors import ConfigError
from fosc_mj.identify.rig_log import RATE_TOLERANCE, RigLog
from fosc_mj.identify.unknowns import SUM, Unknowns, plant_of, quantities_of
from fosc_mj.plant.builder import build_model
from fosc_mj.plant.params import PlantParams
from fosc_mj.scenario import Scenario

WINDOW_S = 0.5
VELOCITY_SPAN = 10  # samples either side of a window's start for its initial velocity
Z_95 = 1.959964
STEP_LOG = 1e-4  # forward-difference step of a log-parameter (0.01 % of the value)
STEP_STATE = np.array([1e-6, 1e-4, 1e-6, 1e-4])  # m, m/s, m, m/s
MAX_ITERATIONS = 40
WARM_ITERATIONS = 12  # a fit started from the other stiction model's: where it needs more, it is the worse model
RELATIVE_DECREASE = 1e-6  # an iteration that lowers the cost by less ends the fit
POSITION_SCALE = 1e6  # residuals of a log of positions: in micrometres
MAX_SUBSTEPS = 100  # engine steps per logged sample: a 1 kHz log on a 10 us timestep
MAX_ENGINE_STEPS = 4_000_000  # engine steps to replay every window once: over an hour at 1 kHz, one step a sample
CHUNK_STEPS = 1_000_000  # engine steps per rollout call (its states: 40 MB for the twin's 5-number state)


@dataclass(frozen=True)
class Fit:
    """The estimates (`values`, SI, of the free and the fixed quantities), their 95 % intervals
    (`low`, `high`), the twin plant, and what was fitted."""

    values: dict[str, float]
    low: dict[str, float]
    high: dict[str, float]
    plant: PlantParams
    stiction: str
    rms_counts: float
    iterations: int
    windows: int
    window_samples: int
    converged: bool
    predicted: list[np.ndarray]  # per log: the twin's positions over its windows (m, n x 2; NaN outside)
    window_states: np.ndarray  # each window's fitted initial state (W x 4: y1, y1', y2, y2' in SI)

    def half_width(self, name: str) -> float:
        """The interval's half-width as a share of the estimate (0 for a known value)."""
        v = self.values[name]
        return 0.5 * (self.high[name] - self.low[name]) / v if v else 0.0


@dataclass
class _Windows:
    starts: list[tuple[int, int]]  # (log, first sample)
    u: np.ndarray  # (W, L * substeps, 1) V
    y: np.ndarray  # (W, L, 2) m
    scale: np.ndarray  # (W, 1, 2): residual units per metre
    x0: np.ndarray  # (W, 4) initial states


def _windows(logs: Sequence[RigLog], samples: int, substeps: int) -> _Windows:
    """Each log cut into whole windows of `samples`, in one pass over its arrays."""
    starts, us, ys, scales, x0 = [], [], [], [], []
    for i, log in enumerate(logs):
        count = log.samples // samples
        if not count:
            continue
        y, t = log.y_m, log.t_s  # y_m divides by the counts per metre: once per log
        first = np.arange(count) * samples
        a, b = np.maximum(first - VELOCITY_SPAN, 0), np.minimum(first + VELOCITY_SPAN, log.samples - 1)
        velocity = (y[b] - y[a]) / (t[b] - t[a])[:, None]  # the central difference over the logged times
        scale = np.asarray(log.counts_per_m if log.counts_per_m is not None else (POSITION_SCALE,) * 2, dtype=float)
        starts += [(i, int(s)) for s in first]
        us.append(np.repeat(log.u_v[: count * samples].reshape(count, samples), substeps, axis=1))
        ys.append(y[: count * samples].reshape(count, samples, 2))
        scales.append(np.broadcast_to(scale, (count, 1, 2)))
        x0.append(np.column_stack([y[first, 0], velocity[:, 0], y[first, 1], velocity[:, 1]]))
    if not starts:
        raise ConfigError(
            f"the logs are shorter than one window ({samples} samples); allowed: logs of at least {samples} samples"
        )
    return _Windows(
        starts, np.concatenate(us)[:, :, None], np.concatenate(ys), np.concatenate(scales), np.concatenate(x0)
    )


def engine_substeps(logs: Sequence[RigLog], timestep_s: float) -> int:
    """Engine steps per logged sample. Every log's period (the rate it starts at) must be within
    `RATE_TOLERANCE` of the first's and of a whole multiple of the engine's timestep (s), at most
    `MAX_SUBSTEPS` of them: the fit replays each sample as that many steps, timer jitter included."""
    period = logs[0].period_s
    within = f"within {100 * RATE_TOLERANCE:g} %"
    for log in logs[1:]:
        if abs(log.period_s - period) > RATE_TOLERANCE * period:
            raise ConfigError(
                f"log {log.source!r} has a period of {log.period_s:g} s, the first {period:g} s; "
                f"allowed: logs of one rate ({within})"
            )
    ratio = period / timestep_s
    if ratio > MAX_SUBSTEPS + 0.5:
        raise ConfigError(
            f"the logs' period {period:g} s is {ratio:.4g} engine timesteps of {timestep_s:g} s; allowed: at most "
            f"{MAX_SUBSTEPS} per sample (a log at a faster rate, or a larger [engine] timestep_s)"
        )
    substeps = round(ratio)
    if substeps < 1 or abs(substeps * timestep_s - period) > RATE_TOLERANCE * period:
        raise ConfigError(
            f"the logs' period {period:g} s is not a whole multiple of the engine's timestep {timestep_s:g} s; "
            f"allowed: [engine] timestep_s dividing it ({within})"
        )
    return substeps


def require_budget(logs: Sequence[RigLog], samples: int, substeps: int) -> None:
    """Refuse, before any window is allocated, logs whose windows need more than `MAX_ENGINE_STEPS`
    engine steps to replay once (each fit iteration replays them about a dozen times)."""
    logged = sum(log.samples // samples * samples for log in logs)
    if logged * substeps > MAX_ENGINE_STEPS:
        raise ConfigError(
            f"the logs' windows need {logged * substeps} engine steps per replay ({logged} samples x {substeps} "
            f"steps); allowed: at most {MAX_ENGINE_STEPS} (shorter logs, or a larger [engine] timestep_s)"
        )


def _spans(windows: int, groups: int, steps_per_window: int) -> list[tuple[int, int]]:
    """Windows [a, b) per rollout call: `groups` copies of each at most `CHUNK_STEPS` engine steps
    together, so the rollout's states array stays bounded whatever the log's length."""
    per = max(1, CHUNK_STEPS // (groups * steps_per_window))
    return [(a, min(a + per, windows)) for a in range(0, windows, per)]


def _residuals(twin: _Twin, windows: _Windows, models: list, x0: np.ndarray, span: tuple[int, int]) -> np.ndarray:
    """Residuals (G x k x M, counts) of windows `span` = [a, b) under each of the G `models`, from
    the initial states `x0` (G x k x 4)."""
    a, b = span
    groups, k = len(models), b - a
    samples = windows.y.shape[1]
    u = np.broadcast_to(windows.u[a:b], (groups, *windows.u[a:b].shape)).reshape(groups * k, -1, 1)
    substeps = u.shape[1] // samples
    pos = twin.positions([m for m in models for _ in range(k)], x0.reshape(groups * k, 4), u, samples, substeps)
    return ((pos.reshape(groups, k, samples, 2) - windows.y[a:b]) * windows.scale[a:b]).reshape(groups, k, -1)


def _cost_residuals(twin: _Twin, windows: _Windows, model, x0: np.ndarray) -> np.ndarray:
    """Every window's residuals (W x M, counts) under one model."""
    W, steps = len(x0), windows.u.shape[1]
    r = np.empty((W, 2 * windows.y.shape[1]))
    for a, b in _spans(W, 1, steps):
        r[a:b] = _residuals(twin, windows, [model], x0[None, a:b], (a, b))[0]
    return r


class _Twin:
    """The compiled twin and a copy of it for each candidate plant."""

    def __init__(self, scenario: Scenario, start: PlantParams):
        self.base = build_model(scenario.replace(plant=start, mismatch={}))
        name2id = mujoco.mj_name2id
        obj = mujoco.mjtObj
        self.bodies = [name2id(self.base, obj.mjOBJ_BODY, n) for n in ("cart1", "cart2")]
        joints = [name2id(self.base, obj.mjOBJ_JOINT, n) for n in ("y1", "y2")]
        self.dofs = [int(self.base.jnt_dofadr[j]) for j in joints]
        self.qpos = [int(self.base.jnt_qposadr[j]) for j in joints]
        self.spring = name2id(self.base, obj.mjOBJ_TENDON, "spring")
        self.motor = name2id(self.base, obj.mjOBJ_ACTUATOR, "motor")
        self.kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.state_size = mujoco.mj_stateSize(self.base, self.kind)
        data = mujoco.MjData(self.base)
        self.rest = np.zeros(self.state_size)
        mujoco.mj_getState(self.base, data, self.rest, self.kind)
        threads = max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1, 8))
        self.datas = [mujoco.MjData(self.base) for _ in range(threads)]

    def model(self, values: dict[str, float]) -> mujoco.MjModel:
        m = copy.copy(self.base)
        (b1, b2), (d1, d2) = self.bodies, self.dofs
        m.body_mass[b1], m.body_mass[b2] = values["mass_cart1_kg"], values["mass_cart2_kg"]
        m.dof_damping[d1], m.dof_damping[d2] = values["damping_cart1_n_s_per_m"], 0.0
        m.actuator_biasprm[self.motor, 2] = -values[SUM]  # b2 + a2 together: both multiply y2'
        m.dof_frictionloss[d1], m.dof_frictionloss[d2] = values["coulomb_cart1_n"], values["coulomb_cart2_n"]
        m.tendon_stiffness[self.spring] = values["spring_stiffness_n_per_m"]
        m.actuator_gainprm[self.motor, 0] = values["motor_force_per_volt_n_per_v"]
        if (m.body_mass[self.bodies] != self.base.body_mass[self.bodies]).any():
            mujoco.mj_setConst(m, mujoco.MjData(m))  # the constraint's scaling follows the masses
        return m

    def positions(self, models: list, x0: np.ndarray, u: np.ndarray, samples: int, substeps: int) -> np.ndarray:
        """Each window's positions at its samples (W x L x 2) from its initial state."""
        init = np.tile(self.rest, (len(x0), 1))
        q1, q2 = (1 + q for q in self.qpos)
        v1, v2 = (1 + self.base.nq + d for d in self.dofs)
        init[:, q1], init[:, v1], init[:, q2], init[:, v2] = x0[:, 0], x0[:, 1], x0[:, 2], x0[:, 3]
        states, _ = rollout.rollout(models, self.datas, init, u, persistent_pool=True)
        after = states[:, substeps - 1 :: substeps][:, : samples - 1][:, :, [q1, q2]]
        return np.concatenate([x0[:, None, [0, 2]], after], axis=1)


SATURATED_SHARE = 0.05  # a log whose command is at or past the voltage limit in more samples is refused


def require_within_limit(logs: Sequence[RigLog], voltage_limit_v: float) -> None:
    """Refuse a log whose command sits at or beyond the amplifier's limit in more than
    `SATURATED_SHARE` of its samples: there the voltage the motor got is not the logged one."""
    for log in logs:
        share = float(np.mean(np.abs(log.u_v) >= voltage_limit_v * (1 - 1e-9)))
        if share > SATURATED_SHARE:
            raise ConfigError(
                f"log {log.source!r} commands {voltage_limit_v:g} V or more in {100 * share:.0f} % of its samples, "
                f"where the amplifier saturates and the motor's voltage is not the logged one; allowed: at most "
                f"{100 * SATURATED_SHARE:g} % (fosc-mj excite stays within 75 % of the limit), or the rig's limit as "
                "--scenario's plant.voltage_limit_v"
            )


def fit(
    logs: Sequence[RigLog],
    scenario: Scenario,
    unknowns: Unknowns,
    *,
    stiction: str = "hard",
    window_s: float = WINDOW_S,
    progress: Callable[[int, float], None] | None = None,
    warm: Fit | None = None,
    max_iterations: int = MAX_ITERATIONS,
) -> Fit:
    """Estimate the free quantities of `unknowns` from `logs`, starting from `scenario`'s plant, or
    from `warm`, a fit of the same logs and windows under the other stiction model."""
    require_within_limit(logs, scenario.plant.voltage_limit_v)
    timestep = scenario.engine.timestep_s
    substeps = engine_substeps(logs, timestep)
    samples = max(10, round(window_s / (substeps * timestep)))
    require_budget(logs, samples, substeps)
    effects = {k: v for k, v in scenario.effects.items() if k != "hard_stiction"}
    if stiction == "hard":
        effects["hard_stiction"] = {}
    start = quantities_of(scenario.plant)
    start.update(unknowns.fixed)
    twin = _Twin(scenario.replace(effects=effects), plant_of(start, unknowns.split_with, scenario.plant))
    windows = _windows(logs, samples, substeps)
    free = unknowns.free
    theta = np.log([(warm.values if warm is not None else start)[name] for name in free])

    def values_of(theta: np.ndarray) -> dict[str, float]:
        return {**start, **dict(zip(free, np.exp(theta), strict=True))}

    W = len(windows.starts)
    x0 = warm.window_states.copy() if warm is not None else windows.x0.copy()
    r = _cost_residuals(twin, windows, twin.model(values_of(theta)), x0)
    cost, damping, iterations, converged = float(np.sum(r * r)), 1e-3, 0, False
    for iterations in range(1, max_iterations + 1):
        jg, jw, r = _jacobian(twin, windows, values_of, theta, x0)
        a, g = np.einsum("wmi,wmj->ij", jg, jg), np.einsum("wmi,wm->i", jg, r)
        b, d, h = np.einsum("wmi,wmj->wij", jg, jw), np.einsum("wmi,wmj->wij", jw, jw), np.einsum("wmi,wm->wi", jw, r)
        improved = False
        while damping < 1e10:
            d_damped = d + damping * np.einsum("wii->wi", d)[:, :, None] * np.eye(4) + 1e-12 * np.eye(4)
            d_inv = np.linalg.inv(d_damped)
            s = a + damping * np.diag(np.diag(a)) - np.einsum("wij,wjk,wlk->il", b, d_inv, b)
            step = -np.linalg.lstsq(s, g - np.einsum("wij,wjk,wk->i", b, d_inv, h), rcond=None)[0]
            dx = -np.einsum("wij,wj->wi", d_inv, h + np.einsum("wij,i->wj", b, step))
            trial = _cost_residuals(twin, windows, twin.model(values_of(theta + step)), x0 + dx)
            trial_cost = float(np.sum(trial * trial))
            if trial_cost < cost:
                relative = (cost - trial_cost) / cost
                theta, x0, cost, damping, improved = theta + step, x0 + dx, trial_cost, max(damping / 3, 1e-9), True
                break
            damping *= 4
        if progress is not None:
            progress(iterations, math.sqrt(cost / r.size))
        if not improved or relative < RELATIVE_DECREASE or np.abs(step).max() < 1e-7:
            converged = improved or damping >= 1e10
            break
    # the last Jacobian: at the optimum, or one step before it, a step that moved the cost less than
    # RELATIVE_DECREASE (a fresh one would cost a tenth of the fit and move no interval)
    covariance = _covariance(jg, jw, r)
    half = Z_95 * np.sqrt(np.maximum(np.diag(covariance), 0.0))
    values = values_of(theta)
    with np.errstate(over="ignore"):  # an unexcited parameter's interval is (0, inf)
        low = {**start, **{n: float(np.exp(theta[i] - half[i])) for i, n in enumerate(free)}}
        high = {**start, **{n: float(np.exp(theta[i] + half[i])) for i, n in enumerate(free)}}
    low.update(unknowns.fixed)
    high.update(unknowns.fixed)
    final = windows.y + _cost_residuals(twin, windows, twin.model(values), x0).reshape(windows.y.shape) / windows.scale
    predicted = [np.full_like(log.y_m, np.nan) for log in logs]
    for (i, s), pos in zip(windows.starts, final, strict=True):
        predicted[i][s : s + samples] = pos
    return Fit(
        values={k: float(v) for k, v in values.items()},
        low=low,
        high=high,
        plant=plant_of(values, unknowns.split_with, scenario.plant),
        stiction=stiction,
        rms_counts=math.sqrt(cost / r.size),
        iterations=iterations,
        windows=W,
        window_samples=samples,
        converged=converged,
        predicted=predicted,
        window_states=x0,
    )


def _jacobian(twin: _Twin, windows: _Windows, values_of, theta: np.ndarray, x0: np.ndarray):
    """(J of the parameters (W x M x P), J of each window's state (W x M x 4), residuals (W x M)),
    by forward differences, a bounded batch of windows per rollout call."""
    W, P, M = len(x0), len(theta), 2 * windows.y.shape[1]
    base = twin.model(values_of(theta))
    models = [base, *(twin.model(values_of(theta + STEP_LOG * np.eye(P)[j])) for j in range(P)), *[base] * 4]
    jg, jw, r0 = np.empty((W, M, P)), np.empty((W, M, 4)), np.empty((W, M))
    for a, b in _spans(W, len(models), windows.u.shape[1]):
        xs = x0[a:b]
        states = np.stack([xs] * (1 + P) + [xs + STEP_STATE[i] * np.eye(4)[i] for i in range(4)])
        r = _residuals(twin, windows, models, states, (a, b))
        r0[a:b] = r[0]
        jg[a:b] = np.moveaxis((r[1 : 1 + P] - r[0]) / STEP_LOG, 0, -1)
        jw[a:b] = np.moveaxis((r[1 + P :] - r[0]) / STEP_STATE[:, None, None], 0, -1)
    return jg, jw, r0


QUANTISATION_VARIANCE = 1.0 / 12.0  # counts^2: rounding to whole counts, the least a residual can be


def _covariance(jg: np.ndarray, jw: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The log-parameters' covariance, with each window's state profiled out: per parameter the
    larger of the cluster-robust one (bread^-1 meat bread^-1 over the windows' scores, robust to
    correlation within a window) and the classical sigma^2 bread^-1 (sigma^2 at least the
    quantisation's), whose inverse is infinite along a direction the log does not excite."""
    d_inv = np.linalg.inv(np.einsum("wmi,wmj->wij", jw, jw) + 1e-12 * np.eye(4))
    projected = jg - np.einsum("wmk,wkl,wli->wmi", jw, d_inv, np.einsum("wmk,wmi->wki", jw, jg))
    bread = np.einsum("wmi,wmj->ij", projected, projected)
    scores = np.einsum("wmi,wm->wi", projected, r)
    W, P = len(r), bread.shape[0]
    meat = scores.T @ scores * W / max(W - 1, 1)
    values, vectors = np.linalg.eigh(bread)
    flat = values <= 1e-12 * max(float(values.max()), 1e-300)
    inverse_values = np.where(flat, np.inf, 1.0 / np.where(flat, 1.0, values))
    finite = ~flat
    sigma2 = max(float(np.sum(r * r)) / max(r.size - P - 4 * W, 1), QUANTISATION_VARIANCE)
    touched = (np.abs(vectors[:, flat]) > 1e-9).any(axis=1) if flat.any() else np.zeros(P, bool)
    classical = np.where(touched, np.inf, sigma2 * (vectors[:, finite] ** 2 @ inverse_values[finite]))
    inverse = vectors[:, finite] @ np.diag(inverse_values[finite]) @ vectors[:, finite].T
    covariance = inverse @ meat @ inverse
    np.fill_diagonal(covariance, np.maximum(np.diag(covariance), classical))
    return covariance
