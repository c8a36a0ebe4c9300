"""The colours every recording and figure shares: one per controller (the same in every panel, in
Rerun and in the PNGs), one per component of theta, and the fixed colours of single series.

The colours are matplotlib's "tab10" as 8-bit RGB, so a PNG drawn with "tab:red" and a Rerun
series of (214, 39, 40) are the same red."""

from __future__ import annotations

from collections.abc import Iterable

RGB = tuple[int, int, int]

TAB10: tuple[RGB, ...] = (
    (31, 119, 180),  # blue
    (255, 127, 14),  # orange
    (44, 160, 44),  # green
    (214, 39, 40),  # red
    (148, 103, 189),  # purple
    (140, 86, 75),  # brown
    (227, 119, 194),  # pink
    (127, 127, 127),  # grey
    (188, 189, 34),  # olive
    (23, 190, 207),  # cyan
)
# each built-in controller's colour wherever it is drawn beside others
CONTROLLER: dict[str, RGB] = {
    "arc": TAB10[3],
    "drc": TAB10[0],
    "pid": TAB10[2],
    "lqr": TAB10[1],
    "adrc": TAB10[4],
    "arc_paper": TAB10[5],
    "diarc": TAB10[6],
}
# theta = (b1, Ff1, Delta1n, b2, Ff2, Delta2n): the first six, as the PNGs' estimate panels
THETA: tuple[RGB, ...] = TAB10[:6]
REFERENCE: RGB = (120, 120, 120)  # y_d, and a bound drawn beside its quantity
BLACK: RGB = (0, 0, 0)


def run_colors(names: Iterable[str]) -> dict[str, RGB]:
    """A colour per run: a controller's own, and for any other name (a variant, a plant) the next
    colour no run of the set has, in order."""
    names = list(names)
    taken = {CONTROLLER[n] for n in names if n in CONTROLLER}
    free = iter([c for c in TAB10 if c not in taken] * (1 + len(names) // len(TAB10)))
    return {n: CONTROLLER[n] if n in CONTROLLER else next(free) for n in names}


def hex_color(rgb: RGB) -> str:
    """'#rrggbb', as matplotlib takes a colour."""
    return "#" + "".join(f"{c:02x}" for c in rgb)


def lighter(rgb: RGB, share: float = 0.55) -> RGB:
    """`rgb` mixed with white (`share` of white): the commanded voltage beside the applied one."""
    return tuple(round(c + (255 - c) * share) for c in rgb)  # type: ignore[return-value]
