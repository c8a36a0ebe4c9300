"""Load (and on first use generate and cache) the ARC kernel derived in `arc_derivation`."""

from __future__ import annotations

import functools
import importlib.util
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from . import arc_derivation


def cache_dir() -> Path:
    """Where generated kernels live: $FOSC_MJ_CACHE, else $XDG_CACHE_HOME/fosc-mj, else ~/.cache."""
    env = os.environ.get("FOSC_MJ_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "fosc-mj"


@functools.cache
def load_kernel(robust: str, compensation: str = "state") -> Callable[..., tuple[float, ...]]:
    """The compiled `arc_kernel` for a robust form, generated once per derivation version."""
    if robust not in arc_derivation.ROBUST_FORMS:
        raise ValueError(f"robust form {robust!r} unknown; valid: {', '.join(arc_derivation.ROBUST_FORMS)}")
    if compensation not in arc_derivation.COMPENSATIONS:
        raise ValueError(f"compensation {compensation!r} unknown; valid: {', '.join(arc_derivation.COMPENSATIONS)}")
    name = f"arc_kernel_{robust}_{compensation}_{arc_derivation.source_fingerprint()}"
    path = cache_dir() / f"{name}.py"
    if not path.is_file():
        source = arc_derivation.generate_source(robust, compensation)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            # Write then rename, so a concurrent first use (a sweep's workers) never reads half a file.
            with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp", delete=False) as tmp:
                tmp.write(source)
            os.replace(tmp.name, path)
        except OSError:
            namespace: dict[str, object] = {}
            exec(compile(source, f"<{name}>", "exec"), namespace)  # our own generated source
            return namespace["arc_kernel"]  # type: ignore[return-value]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.arc_kernel
