"""The comment `fosc-mj show` writes above each field of a scenario file: unit, meaning, allowed range.

Each part comes from where the field is defined, so that nothing here can drift from it:
- the unit from the field's name (SI units in names: `_n_s_per_m` is N s/m, `_per_s` is 1/s);
- the meaning from the comment above the field in its dataclass's source, else from SYMBOLS for
  the controller gains the paper names by a symbol (k1, Gamma, eps2, ...);
- the allowed range from the field's own validator: the field is set to a value no validator
  accepts (NaN, an empty list, "?") and the "allowed: ..." of the one-line error is quoted.
"""

from __future__ import annotations

import dataclasses
import inspect
import io
import math
import re
import tokenize
from functools import cache

from fosc_mj.errors import ConfigError

# What the paper's symbols mean (eqs 9-32); every other field says it in its name or its comment.
SYMBOLS = {
    "k1": "backstepping gain of step 1, z1 = y1 - y_d (1/s)",
    "k2": "feedback gain on z2, the error of y1' (1/s)",
    "k3": "feedback gain on z3 = x3 - alpha2 (1/s)",
    "k4": "feedback gain on z4 = x4 - alpha3 (1/s)",
    "w3": "weight of z3 in the Lyapunov function V4",
    "w4": "weight of z4 in the Lyapunov function V4",
    "c_phi2": "extra gain c_phi2 ||Gamma phi2||^2 added to k2 (eq. 11)",
    "c_phi4": "extra gain c_phi4 ||Gamma phi4|| added to k4 (eq. 26)",
    "gamma": "adaptation rates Gamma of (b1, Ff1, Delta1n, b2, Ff2, Delta2n), diagonal",
    "robust": "form of the robust terms us2, us3, us4",
    "compensation": "model compensation from the states or from the desired trajectory",
    "adaptation": "adaptation function tau",
    "ks2": "robust gain of step 1, on z2 (robust = linear, tanh)",
    "ks3": "robust gain of step 2, on z3 (robust = linear, tanh)",
    "ks4": "robust gain of step 3, on z4, in the voltage u (robust = linear, tanh)",
    "eps2": "robust term's accuracy eps2 (robust = tanh, rigorous); eps_V = eps2 + eps3 + eps4",
    "eps3": "robust term's accuracy eps3 (robust = tanh, rigorous)",
    "eps4": "robust term's accuracy eps4 (robust = tanh, rigorous)",
    "delta1": "bound of the unmodelled disturbance on cart 1 (m/s^2, robust = rigorous)",
    "delta2": "bound of the unmodelled disturbance on cart 2 (m/s^2, robust = rigorous)",
    "h2": "bound h2 of the model error step 1's robust term (on z2) dominates",
    "h3": "bound h3 of the model error step 2's robust term (on z3) dominates",
    "h4": "bound h4 of the model error step 3's robust term (on z4) dominates",
    "lower": "lower bounds of Omega_theta: b1, Ff1, Delta1n, b2, Ff2, Delta2n (N s/m, N)",
    "upper": "upper bounds of Omega_theta: b1, Ff1, Delta1n, b2, Ff2, Delta2n (N s/m, N)",
    "initial": "theta_hat(0): b1, Ff1, Delta1n, b2, Ff2, Delta2n (N s/m, N)",
    "q_state": "LQR state weights of y1, y1', y2, y2'",
    "q_integral": "LQR weight of the integral of z1",
    "r": "LQR weight of u",
}
_UNIT_WORDS = {"kg": "kg", "n": "N", "m": "m", "s": "s", "v": "V", "hz": "Hz", "s2": "s^2"}
_PER_WORDS = {"counts": "counts"}


def unit_of(name: str) -> str:
    """The unit a field's name ends in (`_m_per_s2` -> m/s^2), or "" where it names none."""
    words = re.sub(r"_cart[12]$", "", name).split("_")
    tail: list[str] = []
    for word in reversed(words[1:]):
        if word in _UNIT_WORDS or word in ("per", "sqrt"):
            tail.insert(0, word)
        else:
            break
    if not tail:
        return ""
    lead = words[len(words) - len(tail) - 1]
    top, _, bottom = " ".join(tail).partition("per")
    numerator = " ".join(_UNIT_WORDS[w] for w in top.split()) or _PER_WORDS.get(lead, "1")
    denominator = []
    rest = bottom.split()
    while rest:
        word = rest.pop(0)
        denominator.append(
            f"sqrt({_UNIT_WORDS[rest.pop(0)]})" if word == "sqrt" and rest else _UNIT_WORDS.get(word, word)
        )
    if not denominator:
        return numerator
    below = " ".join(denominator)
    return f"{numerator}/({below})" if len(denominator) > 1 else f"{numerator}/{below}"


@cache
def source_comments(cls: type) -> dict[str, str]:
    """field -> the comment lines right above it (or at its line's end) in `cls`'s source."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    names = {f.name for f in dataclasses.fields(cls)}
    comments: dict[str, str] = {}
    pending: list[str] = []
    line_start = True
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            text = token.string.lstrip("#").strip()
            if line_start:
                pending.append(text)
            else:
                field = token.line.split(":", 1)[0].strip()
                if field in names and field not in comments:
                    comments[field] = text
        elif token.type == tokenize.NAME and line_start:
            if token.string in names and pending:
                comments.setdefault(token.string, " ".join(pending))
            pending = []
            line_start = False
        elif token.type in (tokenize.NEWLINE, tokenize.NL):
            line_start = True
        elif token.type not in (tokenize.INDENT, tokenize.DEDENT):
            line_start = False
    return comments


def allowed_range(instance: object, field: str) -> str:
    """What the field's validator accepts, quoted from its one-line error; "" if it accepts anything."""
    value = getattr(instance, field)
    if isinstance(value, bool):
        probe: object = "?"
    elif isinstance(value, (int, float)):
        probe = math.nan
    elif isinstance(value, str):
        probe = "\x00?"
    elif isinstance(value, tuple):
        probe = ()
    else:
        return ""
    try:
        dataclasses.replace(instance, **{field: probe})
    except ConfigError as exc:
        text = str(exc)
        for marker in ("allowed: ", "valid: "):
            if marker in text:
                allowed = text.split(marker, 1)[1]
                return allowed if marker == "allowed: " else "one of " + allowed
        return ""
    except Exception:  # a validator that does not expect the probe's type says nothing usable
        return ""
    return ""


def comment(instance: object, field: str) -> str:
    """One line: the field's meaning, [unit] and allowed range, as far as each is known."""
    found = (SYMBOLS.get(field, ""), source_comments(type(instance)).get(field, ""))
    meaning = "; ".join(text.rstrip(".") for text in found if text)
    unit = unit_of(field)
    allowed = allowed_range(instance, field)
    parts = [p for p in (meaning, f"[{unit}]" if unit else "", f"allowed: {allowed}" if allowed else "") if p]
    return "; ".join(parts)
