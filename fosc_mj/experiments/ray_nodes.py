"""What runs a job on a Ray cluster: the same fosc-mj on every node, checked before the first job
and on each node a job lands on, and where each job ran (the sweep's placement, kept beside its
table). Two nodes with the same identity run the same Python and the same compiled loop."""

from __future__ import annotations

import functools
import hashlib
import importlib
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import Any

from fosc_mj.errors import ConfigError

# the packages of an installation (the wheel maps controllers, viz and models under fosc_mj)
_PACKAGES = ("fosc_mj", "fosc_mj.controllers", "fosc_mj.viz", "fosc_mj.models")
_SOURCE_SUFFIXES = (".py", ".c", ".h", ".xml", ".toml")


class NodeMismatch(ConfigError):
    """A Ray node runs another fosc-mj (version, source or compiled loop) than this machine."""


def _source_digest() -> str:
    """A digest of every source file of the installed packages, by path relative to its package
    (a package inside another, as the wheel has them, counted once)."""
    roots = [Path(importlib.import_module(name).__path__[0]).resolve() for name in _PACKAGES]
    h = hashlib.sha256()
    for name, root in zip(_PACKAGES, roots, strict=True):
        inner = [r for r in roots if r != root and root in r.parents]
        for path in sorted(root.rglob("*")):
            if path.suffix in _SOURCE_SUFFIXES and "__pycache__" not in path.parts and path.is_file():
                if not any(r in path.parents for r in inner):
                    h.update(f"{name}:{path.relative_to(root).as_posix()}\0".encode())
                    h.update(path.read_bytes())
    return h.hexdigest()[:16]


@functools.cache
def node_identity() -> dict[str, str]:
    """This process's fosc-mj: the version, a digest of its sources, the compiled loop's fingerprint."""
    from fosc_mj.sim.native import installed_fingerprint

    try:
        version = metadata.version("fosc-mj")
    except metadata.PackageNotFoundError:
        version = "not installed"
    return {"fosc_mj": version, "source": _source_digest(), "native": installed_fingerprint()}


def mismatch(expected: dict[str, str], found: dict[str, str], where: str) -> NodeMismatch | None:
    """The one-line refusal of a node whose identity differs from this machine's, else None."""
    differ = [key for key in expected if found.get(key) != expected[key]]
    if not differ:
        return None
    what = ", ".join(f"{key} {found.get(key)!r} (here {expected[key]!r})" for key in differ)
    return NodeMismatch(
        f"the Ray node {where} runs another fosc-mj: {what}; allowed: every node with the same fosc-mj "
        "installation as this machine (the same version, sources and C compiler)"
    )


def _where() -> str:
    import ray

    context = ray.get_runtime_context()
    return f"{context.get_node_id()[:12]} at {ray.util.get_node_ip_address()}"


def identify() -> tuple[str, str, dict[str, str]]:
    """(node id, node address, identity) of the node this runs on: a Ray task."""
    import ray

    return ray.get_runtime_context().get_node_id(), ray.util.get_node_ip_address(), node_identity()


def placed(function: Callable[[Any], Any], expected: dict[str, str], job: Any) -> tuple[Any, str, str]:
    """`function(job)` on a node checked against `expected` (a Ray task), with the node's id and address."""
    refusal = mismatch(expected, node_identity(), _where())
    if refusal is not None:
        raise refusal
    node, address, _ = identify()
    return function(job), node, address


def check_nodes(ray: ModuleType, expected: dict[str, str], *, timeout_s: float = 120.0) -> int:
    """Ask every alive node with CPUs for its identity (one task pinned to each) and refuse, in one
    line, a node whose identity differs; the number of nodes."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    nodes = [n for n in ray.nodes() if n.get("Alive") and n.get("Resources", {}).get("CPU", 0) > 0]
    probe = ray.remote(num_cpus=0)(identify)
    refs = [probe.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)).remote()
            for n in nodes]  # fmt: skip
    for node, address, identity in ray.get(refs, timeout=timeout_s):
        refusal = mismatch(expected, identity, f"{node[:12]} at {address}")
        if refusal is not None:
            raise refusal
    return len(nodes)


PLACEMENT_FILE = "ray_nodes.json"


def write_placement(folder: Path, address: str | None, nodes: dict[str, dict]) -> Path:
    """`ray_nodes.json` in `folder`: the cluster, the fosc-mj every node ran, and each node's runs
    of this command (a --resume writes the runs it made)."""
    import json

    from fosc_mj import outputs

    path = Path(folder) / PLACEMENT_FILE
    document = {"address": address or "local", **node_identity(), "nodes": dict(sorted(nodes.items()))}
    with outputs.atomic(path, label="Ray placement") as tmp:
        tmp.write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
    return path


def placement_line(nodes: dict[str, dict]) -> str:
    """One line: how many runs each node did."""
    parts = [f"{node[:12]} at {entry['address']} ({entry['runs']} runs)" for node, entry in sorted(nodes.items())]
    return f"ran on {len(nodes)} Ray node(s): " + ", ".join(parts)
