"""Ray as a backend of the parallel map: a local cluster of this machine's own (loopback, token,
no dashboard, a private session folder), or a running cluster given by its address."""

from __future__ import annotations

import contextlib
import ipaddress
import os
import secrets
import socket
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence

from fosc_mj.errors import ConfigError

# --- Ray --------------------------------------------------------------------------------------
# A local cluster is this machine's only: its GCS, raylet and workers listen on 127.0.0.1 (Ray binds
# its gRPC servers to loopback when the node's address is 127.0.0.1, which Ray chooses when
# RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0), token authentication is on with a token made in this
# process (RAY_AUTH_TOKEN, inherited by the cluster's processes only; Ray keeps the first token it
# reads for the life of the process, so one token serves every local cluster of a process), and no
# dashboard. Results come back unpickled, so a cluster given by --address must be trusted.
_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
_TOKEN: list[str] = []


def _local_ray_environment() -> dict[str, str | None]:
    if not _TOKEN:
        _TOKEN.append(secrets.token_hex(32))
    return {_LOOPBACK_ENV: "0", "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": _TOKEN[0], "RAY_AUTH_TOKEN_PATH": None}


def _set_environment(values: dict[str, str | None]) -> None:
    """Set each variable to its value; None removes it."""
    for key, value in values.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


@contextlib.contextmanager
def _local_ray():
    """The environment a local cluster starts in (see above), put back as it was afterwards."""
    wanted = _local_ray_environment()
    saved = {k: os.environ.get(k) for k in wanted}
    constants = sys.modules.get("ray._private.ray_constants")  # read at import: set it if Ray is loaded
    saved_flag = getattr(constants, "ENABLE_RAY_CLUSTER", None)
    _set_environment(wanted)
    if constants is not None:
        constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        _set_environment(saved)
        if constants is not None:
            constants.ENABLE_RAY_CLUSTER = saved_flag


def _require_loopback(ray) -> None:
    """Refuse (one line) a local cluster whose node address is not 127.0.0.1: its servers would
    listen on every interface."""
    node_ip = ray.util.get_node_ip_address()
    if node_ip != "127.0.0.1":
        raise ConfigError(
            f"the local Ray cluster would listen on {node_ip}, not 127.0.0.1 only; allowed: a cluster on this "
            "machine's loopback (or --backend process); nothing ran"
        )


def ray_map(function: Callable, jobs: Sequence, address: str | None, workers: int) -> Iterator:
    """`function` over `jobs` on Ray, in order. A local cluster (`address` None or "local") gets
    `workers` CPUs, listens on loopback with a token and is shut down after; a given address must
    answer, or nothing runs."""
    local = address in (None, "local")
    with contextlib.ExitStack() as stack:
        if local:
            stack.enter_context(_local_ray())  # before `import ray`: Ray reads some of it at import
        try:
            import ray
        except ImportError:
            raise ConfigError("--backend ray needs Ray: pip install 'fosc-mj[ray]'; nothing ran") from None
        if not local:
            _require_ray_address(address)
        options = dict(include_dashboard=False, logging_level="ERROR", log_to_driver=False)
        started = not ray.is_initialized()
        if started and local:
            _require_token_mode()
        try:
            if started:
                if local:
                    # Ray's session files (sockets, logs) in a folder of this process's own, 0700, removed
                    # after the shutdown below (the stack unwinds in reverse): not /tmp/ray, mode 0777, kept
                    session = stack.enter_context(_ray_session_folder())
                    ray.init(num_cpus=workers, _temp_dir=session, **options)
                else:
                    ray.init(address=address, **options)
        except Exception as exc:  # Ray raises ConnectionError, RuntimeError, ValueError... for a bad cluster
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise ConfigError(f"cannot join the Ray cluster at {address or 'local'}: {first}; nothing ran") from None
        if started:
            stack.callback(ray.shutdown)
        if local:  # a cluster this process had already joined is held to the same rule
            _require_loopback(ray)
        remote = ray.remote(num_cpus=1)(function)
        refs = [remote.remote(job) for job in jobs]
        for ref in refs:
            yield ray.get(ref)


# Ray's deepest socket, below its folder: /session_<date>_<time>_<pid>/sockets/plasma_store
_RAY_SOCKET_TAIL = 64
_AF_UNIX_PATH_MAX = 107


def _ray_session_folder() -> tempfile.TemporaryDirectory:
    """A 0700 folder of this process's own for a local cluster's session (sockets, logs), removed
    when it ends: in the temporary folder where a socket path there fits AF_UNIX's 107 bytes,
    else in /tmp."""
    base = tempfile.gettempdir()
    if len(base) + len("/fosc-mj-ray-xxxxxxxx") + _RAY_SOCKET_TAIL > _AF_UNIX_PATH_MAX and os.path.isdir("/tmp"):
        base = "/tmp"
    return tempfile.TemporaryDirectory(prefix="fosc-mj-ray-", dir=base, ignore_cleanup_errors=True)


def _require_token_mode() -> None:
    from ray._raylet import AuthenticationMode, get_authentication_mode

    if get_authentication_mode() != AuthenticationMode.TOKEN:
        raise ConfigError(
            "a local Ray cluster runs with token authentication only, and this process loaded Ray with it off "
            "(RAY_AUTH_MODE=disabled); allowed: RAY_AUTH_MODE unset or token; nothing ran"
        )


def address_host(address: str) -> str | None:
    """The host of HOST:PORT or ray://HOST:PORT (brackets of an IPv6 literal removed), or None."""
    host, sep, port = address.split("://", 1)[-1].rpartition(":")
    return host.strip("[]") if sep and host else None


def is_loopback_host(host: str | None) -> bool:
    if host == "localhost":
        return True
    try:
        return host is not None and ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def untrusted_cluster_warning(address: str | None) -> str | None:
    """A one-line warning for `--address` to a cluster that is not this machine's loopback (or
    `auto`, whatever cluster the address file names), else None."""
    if address in (None, "local") or is_loopback_host(address_host(address)):
        return None
    return (
        f"results are unpickled from the Ray cluster at {address}, which can run any code as you: "
        "use a cluster you trust (started by you, reachable only by you, with token authentication)"
    )


def _require_ray_address(address: str) -> None:
    """Fail at once, with one line, when nothing listens at HOST:PORT (Ray would retry for minutes)."""
    if address in ("auto", "local"):
        return
    target = address.split("://", 1)[-1]
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ConfigError(f"--address {address!r} is invalid; allowed: HOST:PORT, ray://HOST:PORT or auto")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=3.0).close()
    except OSError as exc:
        reason = exc.strerror or exc
        raise ConfigError(f"the Ray cluster at {address} does not answer ({reason}); nothing ran") from None
    except (ValueError, OverflowError):  # a port beyond 65535
        raise ConfigError(f"--address {address!r} is invalid; allowed: HOST:PORT with a port up to 65535") from None


