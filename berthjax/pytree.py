"""Frozen dataclasses registered as JAX pytrees.

Every state and parameter object in berthjax is a :func:`pytree_dataclass`:
an immutable dataclass whose fields are pytree leaves (arrays, scalars or
nested pytrees), except fields declared with :func:`static_field`, which are
hashable Python values carried in the tree structure (they select code paths,
so changing one recompiles).

Functions take these objects and return new ones (``obj.replace(...)``);
nothing is mutated and there is no hidden global state.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import jax

T = TypeVar("T")

__all__ = ["pytree_dataclass", "static_field"]


def static_field(default: Any = dataclasses.MISSING, **kwargs: Any) -> Any:
    """A dataclass field kept in the pytree *structure* instead of its leaves."""
    metadata = dict(kwargs.pop("metadata", {}) or {})
    metadata["static"] = True
    return dataclasses.field(default=default, metadata=metadata, **kwargs)


def pytree_dataclass(cls: type[T]) -> type[T]:
    """Turn ``cls`` into a frozen dataclass registered as a pytree node."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    data_names = [f.name for f in fields if not f.metadata.get("static", False)]
    meta_names = [f.name for f in fields if f.metadata.get("static", False)]
    jax.tree_util.register_dataclass(cls, data_fields=data_names, meta_fields=meta_names)

    def replace(self: T, **changes: Any) -> T:
        """A copy with the given fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    cls.replace = replace  # type: ignore[attr-defined]
    return cls
