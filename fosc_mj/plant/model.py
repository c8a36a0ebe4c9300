"""The MuJoCo plant: the MJCF in `models/`, edited from `PlantParams` through `mujoco.MjSpec`.

`load()` is the only way the project builds a model, so the numbers in `PlantParams` and the
compiled model cannot drift; `params_from_model()` reads them back (tests prove the round trip).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from fosc_mj.errors import ConfigError, is_finite_number, require, unknown_name
from fosc_mj.plant.params import PlantParams

MODEL_FILENAME = "floating_oscillator.xml"
INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


@dataclass(frozen=True)
class EngineOptions:
    """How MuJoCo integrates the plant.

    `noslip_iterations` = 0 keeps MuJoCo's soft frictionloss (a stuck cart pushed by 1 N below its
    breakaway creeps at ~1e-3 m/s under the default plant); >= 1 makes stiction hard, as on the
    real testbed.
    Two settings lower the cost without changing the dynamics (tests/plant/test_engine_settings.py):
    `islands` = False disables constraint-island discovery (`mjDSBL_ISLAND`), about 15-20 % of
    a step for the two frictionloss rows. Without islands Newton stops after one iteration at
    MuJoCo's tolerance 1e-8, off the island solver's answer by up to 1e-7 m over a closed-loop
    run; `solver_tolerance` = 1e-12 lets it converge (at no measurable cost), and then the two
    agree to 1e-15 m and both stay within 1e-11 m of MuJoCo's defaults.
    """

    timestep_s: float = 1e-3
    integrator: str = "implicitfast"
    noslip_iterations: int = 0
    islands: bool = False
    solver_tolerance: float = 1e-12

    def __post_init__(self) -> None:
        ts = self.timestep_s
        require(
            is_finite_number(ts) and 1e-6 <= ts <= 0.01,
            "timestep_s",
            ts,
            "a number in [1e-6, 0.01] s",
        )
        if self.integrator not in INTEGRATORS:
            raise unknown_name("integrator", str(self.integrator), INTEGRATORS)
        ni = self.noslip_iterations
        require(
            isinstance(ni, int) and not isinstance(ni, bool) and 0 <= ni <= 100,
            "noslip_iterations",
            ni,
            "an integer in [0, 100]",
        )
        require(isinstance(self.islands, bool), "islands", self.islands, "true or false")
        tol = self.solver_tolerance
        require(
            is_finite_number(tol) and 0 <= tol <= 1e-3,
            "solver_tolerance",
            tol,
            "a number in [0, 1e-3] (MuJoCo's default is 1e-8)",
        )


def default_model_path() -> Path:
    """The MJCF shipped with the package (package data `fosc_mj/models/` in a wheel)."""
    return Path(str(resources.files("fosc_mj.models").joinpath(MODEL_FILENAME)))


def load_spec(path: str | Path | None = None) -> mujoco.MjSpec:
    """Parse an MJCF file into an editable spec; a missing or malformed file is a `ConfigError`."""
    path = Path(path) if path is not None else default_model_path()
    if not path.is_file():
        raise ConfigError(f"model file {str(path)!r} does not exist; allowed: a readable MJCF file")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        first = " ".join(str(exc).split())
        raise ConfigError(f"model file {str(path)!r} is not valid MJCF: {first}") from None


def apply_params(spec: mujoco.MjSpec, params: PlantParams) -> None:
    """Write every field of `params` into the named elements of `spec`."""
    p = params
    _element(spec.geom, "cart1_box").mass = p.mass_cart1_kg
    _element(spec.geom, "cart2_box").mass = p.mass_cart2_kg
    y1, y2 = _element(spec.joint, "y1"), _element(spec.joint, "y2")
    y1.damping[0], y2.damping[0] = p.damping_cart1_n_s_per_m, p.damping_cart2_n_s_per_m
    y1.frictionloss, y2.frictionloss = p.coulomb_cart1_n, p.coulomb_cart2_n
    spring = _element(spec.tendon, "spring")
    spring.stiffness[0] = p.spring_stiffness_n_per_m
    spring.springlength[:] = 0.0
    motor = _element(spec.actuator, "motor")
    motor.gainprm[0] = p.motor_force_per_volt_n_per_v
    motor.biasprm[:3] = (0.0, 0.0, -p.motor_back_emf_damping_n_s_per_m)
    motor.ctrlrange = (-p.voltage_limit_v, p.voltage_limit_v)
    motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE


def apply_engine(spec: mujoco.MjSpec, engine: EngineOptions) -> None:
    spec.option.timestep = engine.timestep_s
    spec.option.integrator = INTEGRATORS[engine.integrator]
    spec.option.noslip_iterations = engine.noslip_iterations
    spec.option.tolerance = engine.solver_tolerance
    island = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    # MuJoCo resets the state to the model's rest pose where it meets a bad position, velocity or
    # acceleration (autoreset): a run would go on from rest and could read as tracking. Without
    # it the bad state stays, where the loops' divergence check sees it, beside the warning.
    flags = spec.option.disableflags | int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    spec.option.disableflags = (flags & ~island) if engine.islands else (flags | island)


def load(
    params: PlantParams | None = None,
    engine: EngineOptions | None = None,
    *,
    model_path: str | Path | None = None,
    edit=None,
    **overrides: float,
) -> mujoco.MjModel:
    """Compile the plant with `params` (default: the paper's) and any `PlantParams` field overrides.

    Example: `load(mass_cart1_kg=1.2, engine=EngineOptions(noslip_iterations=3))`. `edit(spec)`, if
    given, changes the spec last (engine effects add bodies, dynamics, limits).
    """
    params = (params or PlantParams()).with_overrides(**overrides)
    spec = load_spec(model_path)
    apply_params(spec, params)
    apply_engine(spec, engine or EngineOptions())
    if edit is not None:  # e.g. fosc_mj.plant.effects.edit_spec: effects that change the model itself
        edit(spec)
    return compile_spec(spec)


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    if mujoco.get_mjcb_control() is not None:
        # Compiling runs the pipeline on an internal mjData that a Python callback cannot see.
        raise ConfigError("cannot compile a model while a control callback is installed; build models first")
    try:
        return spec.compile()
    except ValueError as exc:
        raise ConfigError(f"the model does not compile: {' '.join(str(exc).split())}") from None


def params_from_model(model: mujoco.MjModel) -> PlantParams:
    """Read the plant parameters back from a compiled model."""
    j1, j2 = _id(model, mujoco.mjtObj.mjOBJ_JOINT, "y1"), _id(model, mujoco.mjtObj.mjOBJ_JOINT, "y2")
    b1, b2 = (_id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in ("cart1", "cart2"))
    spring = _id(model, mujoco.mjtObj.mjOBJ_TENDON, "spring")
    motor = _id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "motor")
    d1, d2 = model.jnt_dofadr[j1], model.jnt_dofadr[j2]
    lo, hi = model.actuator_ctrlrange[motor]
    require(math.isclose(-lo, hi), "motor ctrlrange", (lo, hi), "a symmetric range (-V, V)")
    return PlantParams(
        mass_cart1_kg=float(model.body_mass[b1]),
        mass_cart2_kg=float(model.body_mass[b2]),
        spring_stiffness_n_per_m=float(np.ravel(model.tendon_stiffness[spring])[0]),
        damping_cart1_n_s_per_m=float(np.ravel(model.dof_damping[d1])[0]),
        damping_cart2_n_s_per_m=float(np.ravel(model.dof_damping[d2])[0]),
        coulomb_cart1_n=float(model.dof_frictionloss[d1]),
        coulomb_cart2_n=float(model.dof_frictionloss[d2]),
        motor_force_per_volt_n_per_v=float(model.actuator_gainprm[motor, 0]),
        motor_back_emf_damping_n_s_per_m=float(-model.actuator_biasprm[motor, 2]),
        voltage_limit_v=float(hi),
    )


def _element(find, name: str):
    element = find(name)
    if element is None:
        raise ConfigError(f"the MJCF has no element named {name!r}; fosc-mj needs it (see {MODEL_FILENAME})")
    return element


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        raise ConfigError(f"the model has no {kind.name[6:].lower()} named {name!r}")
    return index


__all__ = [
    "EngineOptions",
    "apply_engine",
    "apply_params",
    "default_model_path",
    "load",
    "load_spec",
    "params_from_model",
]
