"""`Registry`: named entries (controllers, effects) in registration order, read by every command.

A registry is a read-only `Mapping` from name to entry: iterating it gives the names, so it serves
as argparse `choices`, in `unknown_name` lists and in loops. Entries are added with `register`
(and removed with `unregister`); `registered` adds one for the length of a `with` block.
"""

from __future__ import annotations

import contextlib
import keyword
from collections.abc import Iterator, Mapping
from typing import Generic, Protocol, TypeVar

from fosc_mj.errors import ConfigError, unknown_name


class Named(Protocol):
    @property
    def name(self) -> str: ...


T = TypeVar("T", bound=Named)


def is_identifier(name: object) -> bool:
    """A name usable as a TOML key, a `--set` section and a file stem: lower case, digits, `_`."""
    return (
        isinstance(name, str)
        and name.isidentifier()
        and name == name.lower()
        and not keyword.iskeyword(name)
        and not name.startswith("_")
    )


class Registry(Mapping[str, T], Generic[T]):
    """Entries of one `kind` ("controller", "effect") by name, in the order they were registered."""

    def __init__(self, kind: str):
        self.kind = kind
        self._entries: dict[str, T] = {}

    def __getitem__(self, name: str) -> T:
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._entries))

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}: {', '.join(self._entries)})"

    def lookup(self, name: str) -> T:
        """The entry `name`, or a one-line `ConfigError` listing the registered names."""
        if name not in self._entries:
            raise unknown_name(self.kind, str(name), self._entries)
        return self._entries[name]

    def register(self, entry: T) -> T:
        """Add `entry` under `entry.name` (a new name); returns it."""
        name = entry.name
        if not is_identifier(name):
            raise ConfigError(
                f"{self.kind} name {name!r} is invalid; allowed: lower-case letters, digits and _, not leading _"
            )
        if name in self._entries:
            raise ConfigError(f"{self.kind} {name!r} is already registered; allowed: a new name (or unregister it)")
        self._entries[name] = entry
        return entry

    def unregister(self, name: str) -> T:
        """Remove the entry `name` and return it."""
        self.lookup(name)
        return self._entries.pop(name)

    @contextlib.contextmanager
    def registered(self, entry: T) -> Iterator[T]:
        """`entry` registered inside the block and unregistered after it, whatever happens."""
        self.register(entry)
        try:
            yield entry
        finally:
            self._entries.pop(entry.name, None)
