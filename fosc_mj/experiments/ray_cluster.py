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
def _environment(wanted: dict[str, str | None], *, loopback: bool):
    """Ray's environment for one cluster, put back as it was afterwards. `loopback`: Ray keeps
    127.0.0.1 as this node's address (else it swaps a loopback address for the machine's outward
    one, and a client of a cluster on 127.0.0.1 dials a port nobody listens on)."""
    if loopback:
        wanted = {_LOOPBACK_ENV: "0", **wanted}
    saved = {k: os.environ.get(k) for k in wanted}
    constants = sys.modules.get("ray._private.ray_constants")  # read at import: set it if Ray is loaded
    saved_flag = getattr(constants, "ENABLE_RAY_CLUSTER", None)
    _set_environment(wanted)
    if constants is not None and loopback:
        constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        _set_environment(saved)
        if constants is not None:
            constants.ENABLE_RAY_CLUSTER = saved_flag


def _local_ray():
    """The environment a local cluster starts in (see above)."""
    return _environment(_local_ray_environment(), loopback=True)


def _require_loopback(ray) -> None:
    """Refuse (one line) a local cluster whose node address is not 127.0.0.1: its servers would
    listen on every interface."""
    node_ip = ray.util.get_node_ip_address()
    if node_ip != "127.0.0.1":
        raise ConfigError(
            f"the local Ray cluster would listen on {node_ip}, not 127.0.0.1 only; allowed: a cluster on this "
            "machine's loopback (or --backend process); nothing ran"
        )


def ray_map(
    function: Callable, jobs: Sequence, address: str | None, workers: int, nodes: dict | None = None
) -> Iterator:
    """`function` over `jobs` on Ray, in order. A local cluster (`address` None or "local") gets
    `workers` CPUs, listens on loopback with a token and is shut down after; a given address must
    answer, with its own authentication (the user's token file or RAY_AUTH_TOKEN), and is joined,
    never started. Every node must run this machine's fosc-mj (`ray_nodes`). `nodes`, if given,
    is filled with where the jobs ran: node id -> {"address", "runs"}. Leaving early ends this
    driver's job, and with it the jobs not yet finished."""
    local = address in (None, "local")
    with contextlib.ExitStack() as stack:
        if local:
            stack.enter_context(_local_ray())  # before `import ray`: Ray reads some of it at import
        else:
            stack.enter_context(_environment({}, loopback=is_loopback_host(address_host(address))))
        try:
            import ray
        except ImportError:
            raise ConfigError("--backend ray needs Ray: pip install 'fosc-mj[ray]'; nothing ran") from None
        if not local:
            _require_ray_address(address)
        started = not ray.is_initialized()
        if started and local:
            _require_token_mode()
        if started:
            # Ray's session files (sockets, logs) in a folder of this process's own, 0700, removed after
            # the shutdown below (the stack unwinds in reverse): not /tmp/ray, mode 0777, kept
            session = stack.enter_context(_ray_session_folder()) if local else None
            _join(ray, address, workers, session)
            stack.callback(ray.shutdown)
        if local:  # a cluster this process had already joined is held to the same rule
            _require_loopback(ray)
        yield from _run_on_cluster(ray, function, jobs, nodes)


def _join(ray, address: str | None, workers: int, session: str | None) -> None:
    """Start a local cluster in `session` (None: join the one at `address`); one line if it fails."""
    options = dict(include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    try:
        with _stderr_to_nowhere():
            if session is not None:
                ray.init(num_cpus=workers, _temp_dir=session, **options)
            else:
                ray.init(address=address, **options)
    except Exception as exc:  # Ray raises ConnectionError, RuntimeError, ValueError... for a bad cluster
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0].split(". ")[0].rstrip(".")
        where = f"cannot join the Ray cluster at {address or 'local'}"
        if "AuthToken" in first or "uthentication token" in first:
            raise ConfigError(
                f"{where}: it refused this machine's token; allowed: the cluster's own token (`ray get-auth-token` "
                "on its head) in ~/.ray/auth_token, the file RAY_AUTH_TOKEN_PATH names, or RAY_AUTH_TOKEN; nothing ran"
            ) from None
        raise ConfigError(f"{where}: {first}; nothing ran") from None


@contextlib.contextmanager
def _stderr_to_nowhere():
    """File descriptor 2 to /dev/null: Ray's C++ core writes its retries and refusals there (a GCS
    not yet reached, a token refused) while it joins; what went wrong reaches the user as one line."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as nowhere:
            os.dup2(nowhere.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _run_on_cluster(ray, function: Callable, jobs: Sequence, nodes: dict | None) -> Iterator:
    from fosc_mj.experiments import ray_nodes

    expected = ray_nodes.node_identity()
    _one_line_errors(ray, lambda: ray_nodes.check_nodes(ray, expected), ran=False)
    remote = ray.remote(num_cpus=1)(ray_nodes.placed)
    refs = [remote.remote(function, expected, job) for job in jobs]
    # Leaving early (Ctrl-C, an error) cancels nothing task by task: forced cancels racing the
    # tasks' completions abort Ray's core worker. The shutdown `ray_map` makes on the way out ends
    # this driver's job, and Ray stops the job's tasks and workers with it.
    for ref in refs:
        result, node, node_address = _one_line_errors(ray, lambda ref=ref: ray.get(ref), ran=True)
        if nodes is not None:
            entry = nodes.setdefault(node, {"address": node_address, "runs": 0})
            entry["runs"] += 1
        yield result


def _one_line_errors(ray, call: Callable, *, ran: bool):
    """`call()`, with a task's refusal, a node that cannot load fosc-mj, or a failing cluster
    raised as one line (`ran`: whether runs may already be finished, kept for --resume)."""
    kept = "the finished runs are kept (--resume)" if ran else "nothing ran"
    try:
        return call()
    except ray.exceptions.RayTaskError as exc:
        cause = getattr(exc, "cause", None)
        if isinstance(cause, ConfigError):
            raise ConfigError(str(cause)) from None
        if isinstance(cause, ImportError | AttributeError):  # the node has no fosc-mj, or another one
            raise ConfigError(
                f"a Ray node cannot load fosc-mj ({type(cause).__name__}: {cause}); allowed: every node with the "
                f"same fosc-mj installation as this machine; {kept}"
            ) from None
        raise
    except ray.exceptions.RayError as exc:  # a node lost, out of memory, an object lost, a timeout
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise ConfigError(f"the Ray cluster failed ({type(exc).__name__}: {first}); {kept}") from None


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


# HTTP/2's client preface and an empty SETTINGS frame: a gRPC server (Ray's GCS, or its client
# server behind ray://) answers with a SETTINGS frame of its own (type 4, the frame's 4th byte)
_HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
_ANSWER_TIMEOUT_S = 3.0


def _require_ray_address(address: str) -> None:
    """Fail at once, with one line, when no gRPC server answers at HOST:PORT (Ray would retry for
    minutes, at a port that is closed or that something else holds)."""
    if address in ("auto", "local"):
        return
    target = address.split("://", 1)[-1]
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ConfigError(f"--address {address!r} is invalid; allowed: HOST:PORT, ray://HOST:PORT or auto")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=_ANSWER_TIMEOUT_S) as connection:
            connection.settimeout(_ANSWER_TIMEOUT_S)
            connection.sendall(_HTTP2_PREFACE)
            answer = _read(connection, 9)
    except OSError as exc:
        reason = exc.strerror or exc
        raise ConfigError(f"the Ray cluster at {address} does not answer ({reason}); nothing ran") from None
    except (ValueError, OverflowError):  # a port beyond 65535
        raise ConfigError(f"--address {address!r} is invalid; allowed: HOST:PORT with a port up to 65535") from None
    if len(answer) < 4 or answer[3] != 4:
        raise ConfigError(
            f"the Ray cluster at {address} does not answer: what listens there is not Ray's GCS (no gRPC "
            "server); allowed: the address `ray start --head` printed; nothing ran"
        )


def _read(connection: socket.socket, size: int) -> bytes:
    """Up to `size` bytes, fewer where the peer closes or stays silent."""
    data = b""
    with contextlib.suppress(TimeoutError, OSError):
        while len(data) < size:
            chunk = connection.recv(size - len(data))
            if not chunk:
                break
            data += chunk
    return data
