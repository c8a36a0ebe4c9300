"""Print the formulas of `fosc_mj.controllers.formulas` as C99, operation for operation.

sympy's printers would reorder sums and products (its Add and Mul are canonical), which changes
rounding; this printer walks the Python syntax tree instead and parenthesises every operation, so
the C evaluates exactly what Python evaluates, in the same order. It knows only the small subset
the formulas module keeps to and rejects anything else, naming the function and the line.

A formula returning one expression becomes `static double f(...)`; one returning a tuple of names
becomes `static void f(..., double *out)` with `enum { f__name = i, ..., f__COUNT }` naming the
slots of `out`. Parameters annotated `int` are `int64_t` (flags), all others `double`.
"""

from __future__ import annotations

import ast
import inspect
import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from fosc_mj.controllers import formulas
from fosc_mj.measurement import noisy
from fosc_mj.plant.effects.disturbance import disturbance_force

_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_COMPARE = {ast.Lt: "<", ast.Gt: ">", ast.LtE: "<=", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
_BOOL = {ast.And: "&&", ast.Or: "||"}
# math functions a formula may call (imported from Python's math, which wraps the same C library)
LIBM = ("sin", "tanh")
# what the compiled loop is given: the controllers' and the measurement stage's formulas, then the
# plant's (the disturbance effect's force) and the noise of the sensors and the sensor_noise effect
FUNCTIONS = (*formulas.FORMULAS, disturbance_force, noisy)


class FormulaSyntaxError(ValueError):
    """A formula uses Python the C printer cannot translate exactly."""


@dataclass(frozen=True)
class Formula:
    """One parsed formula: its parameters (name, C type), its outputs (None: a single value), its tree."""

    name: str
    params: tuple[tuple[str, str], ...]
    outputs: tuple[str, ...] | None
    node: ast.FunctionDef


def _definition(fn: Callable) -> ast.FunctionDef:
    node = ast.parse(textwrap.dedent(inspect.getsource(fn))).body[0]
    if not isinstance(node, ast.FunctionDef) or node.decorator_list:
        raise FormulaSyntaxError(f"{fn.__name__}: a formula is a plain function")
    return node


def parse(functions: Sequence[Callable] = FUNCTIONS) -> dict[str, Formula]:
    """Every formula of `functions` (by name, in order), read from its source."""
    out: dict[str, Formula] = {}
    for fn in functions:
        node = _definition(fn)
        params = []
        for arg in node.args.args:
            kind = arg.annotation.id if isinstance(arg.annotation, ast.Name) else None
            if kind not in ("float", "int"):
                raise FormulaSyntaxError(f"{node.name}: parameter {arg.arg} needs a float or int annotation")
            params.append((arg.arg, "int64_t" if kind == "int" else "double"))
        ret = node.body[-1]
        if not isinstance(ret, ast.Return) or ret.value is None:
            raise FormulaSyntaxError(f"{node.name}: the last statement must return a value")
        outputs = None
        if isinstance(ret.value, ast.Tuple):
            if not all(isinstance(e, ast.Name) for e in ret.value.elts):
                raise FormulaSyntaxError(f"{node.name}: a tuple return must list names (they name the outputs)")
            outputs = tuple(e.id for e in ret.value.elts)
        out[node.name] = Formula(node.name, tuple(params), outputs, node)
    return out


class _Printer:
    def __init__(self, formula: Formula, known: dict[str, Formula]):
        self.f, self.known = formula, known
        self.names = {name for name, _ in formula.params}
        self.temp = 0

    def fail(self, node: ast.AST, what: str) -> FormulaSyntaxError:
        return FormulaSyntaxError(f"{self.f.name}, line {getattr(node, 'lineno', '?')}: {what}")

    def expr(self, node: ast.expr) -> str:
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            return f"({self.expr(node.left)} {_BINARY[type(node.op)]} {self.expr(node.right)})"
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return f"(-{self.expr(node.operand)})"
        if isinstance(node, ast.Compare) and len(node.ops) == 1 and type(node.ops[0]) in _COMPARE:
            return f"({self.expr(node.left)} {_COMPARE[type(node.ops[0])]} {self.expr(node.comparators[0])})"
        if isinstance(node, ast.BoolOp) and type(node.op) in _BOOL:
            return "(" + f" {_BOOL[type(node.op)]} ".join(self.expr(v) for v in node.values) + ")"
        if isinstance(node, ast.IfExp):
            return f"({self.expr(node.test)} ? {self.expr(node.body)} : {self.expr(node.orelse)})"
        if isinstance(node, ast.Name):
            if node.id not in self.names:
                raise self.fail(node, f"{node.id} is neither a parameter nor assigned before")
            return node.id
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            value = float(node.value)
            if value != value or value in (float("inf"), float("-inf")):
                raise self.fail(node, "only finite constants")
            return repr(value)  # the shortest digits that read back as the same double
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in LIBM:
            if len(node.args) != 1 or node.keywords:
                raise self.fail(node, f"{node.func.id} takes one positional argument")
            return f"{node.func.id}({self.expr(node.args[0])})"
        if isinstance(node, ast.Call):
            callee = self.callee(node)
            if callee.outputs is not None:
                raise self.fail(node, f"{callee.name} returns a tuple: unpack it in its own assignment")
            return f"{callee.name}({', '.join(self.expr(a) for a in node.args)})"
        raise self.fail(node, f"{ast.dump(node)[:60]} is outside what the C printer translates")

    def callee(self, node: ast.Call) -> Formula:
        if not isinstance(node.func, ast.Name) or node.func.id not in self.known or node.keywords:
            raise self.fail(node, "calls only formulas printed before this one, with positional arguments")
        callee = self.known[node.func.id]
        if len(node.args) != len(callee.params):
            raise self.fail(node, f"{callee.name} takes {len(callee.params)} arguments")
        return callee

    def declare(self, node: ast.AST, name: str) -> None:
        if name in self.names:
            raise self.fail(node, f"{name} is assigned twice (each name is assigned once)")
        self.names.add(name)

    def statement(self, node: ast.stmt) -> list[str]:
        if not isinstance(node, ast.Assign) or len(node.targets) != 1:
            raise self.fail(node, "only single assignments and a final return")
        target = node.targets[0]
        if isinstance(target, ast.Name):
            value = self.expr(node.value)
            self.declare(node, target.id)
            return [f"  const double {target.id} = {value};"]
        if isinstance(target, ast.Tuple) and isinstance(node.value, ast.Call):
            callee = self.callee(node.value)
            names = [t.id if isinstance(t, ast.Name) else None for t in target.elts]
            if callee.outputs is None or None in names or len(names) != len(callee.outputs):
                raise self.fail(node, f"unpack {callee.name}'s {len(callee.outputs or ())} outputs into names")
            args = ", ".join(self.expr(a) for a in node.value.args)
            tmp = f"t{self.temp}_"
            self.temp += 1
            lines = [f"  double {tmp}[{callee.name}__COUNT];", f"  {callee.name}({args}, {tmp});"]
            for name, slot in zip(names, callee.outputs, strict=True):
                self.declare(node, name)
                lines.append(f"  const double {name} = {tmp}[{callee.name}__{slot}];")
            return lines
        raise self.fail(node, "assign to a name, or unpack a formula's tuple into names")

    def function(self) -> str:
        f = self.f
        body = f.node.body[:-1]
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            body = body[1:]  # the docstring
        params = [f"{ctype} {name}" for name, ctype in f.params]
        lines = []
        if f.outputs is not None:
            slots = ", ".join(f"{f.name}__{n} = {i}" for i, n in enumerate(f.outputs))
            lines.append(f"enum {{ {slots}, {f.name}__COUNT = {len(f.outputs)} }};")
            lines.append(f"static void {f.name}({', '.join([*params, 'double *out'])}) {{")
        else:
            lines.append(f"static double {f.name}({', '.join(params)}) {{")
        for node in body:
            lines += self.statement(node)
        ret = f.node.body[-1].value
        if f.outputs is None:
            lines.append(f"  return {self.expr(ret)};")
        else:
            for i, elt in enumerate(ret.elts):
                lines.append(f"  out[{i}] = {self.expr(elt)};  /* {f.outputs[i]} */")
        lines.append("}")
        return "\n".join(lines) + "\n"


def c_source(functions: Sequence[Callable] = FUNCTIONS) -> str:
    """The C99 of every formula of `functions`, each after those it calls."""
    parsed = parse(functions)
    known: dict[str, Formula] = {}
    parts = ["/* Generated by fosc_mj.sim.native.formula_c from fosc_mj.controllers.formulas. */\n"]
    for name, formula in parsed.items():
        parts.append(_Printer(formula, known).function())
        known[name] = formula
    return "\n".join(parts)


def c_exports(functions: Sequence[Callable] = FUNCTIONS) -> str:
    """`void fosc_formula_<name>(const double *in, double *out)` for each formula: its arguments in
    order from `in` (flags rounded to int64), its outputs into `out`. Tests call them to hold the
    printed C to the Python definitions bit for bit; the loop never does."""
    lines = []
    for f in parse(functions).values():
        args = [f"(int64_t)in[{i}]" if ctype == "int64_t" else f"in[{i}]" for i, (_, ctype) in enumerate(f.params)]
        called = f"{f.name}({', '.join(args if f.outputs is None else [*args, 'out'])})"
        body = called if f.outputs is not None else f"out[0] = {called}"
        lines.append(f"void fosc_formula_{f.name}(const double *in, double *out) {{ {body}; }}")
    return "\n".join(lines) + "\n"


def call(formula: Formula, bind: Callable[[str], str], out: str | None = None) -> str:
    """C text calling `formula` with each parameter bound by name (`bind(name)` gives the C
    expression), writing into the array `out` for a tuple formula."""
    args = [bind(name) for name, _ in formula.params]
    if formula.outputs is not None:
        if out is None:
            raise ValueError(f"{formula.name} returns a tuple: name the array it writes")
        args.append(out)
    return f"{formula.name}({', '.join(args)})"
