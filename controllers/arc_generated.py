"""Load (and on first use generate and cache) the ARC kernel derived in `arc_derivation`.

The generated source is kept in the verified cache (`fosc_mj.cache`): it runs from the bytes
whose digest was checked, never imported by name, and no bytecode is written beside it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

from fosc_mj import cache

from . import arc_derivation


@functools.cache
def load_kernel(robust: str, compensation: str = "state") -> Callable[..., tuple[float, ...]]:
    """The compiled `arc_kernel` for a robust form, generated once per derivation version."""
    if robust not in arc_derivation.ROBUST_FORMS:
        raise ValueError(f"robust form {robust!r} unknown; valid: {', '.join(arc_derivation.ROBUST_FORMS)}")
    if compensation not in arc_derivation.COMPENSATIONS:
        raise ValueError(f"compensation {compensation!r} unknown; valid: {', '.join(arc_derivation.COMPENSATIONS)}")
    name = f"arc_kernel_{robust}_{compensation}_{arc_derivation.source_fingerprint()}"
    source = cache.fetch_or_build(
        f"{name}.py", lambda: arc_derivation.generate_source(robust, compensation).encode()
    )
    return cache.exec_python(source, name)["arc_kernel"]  # type: ignore[return-value]
