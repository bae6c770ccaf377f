"""Action representations by name: a policy's ``representation`` option is a name here or the class
path of any `ActionRepresentation` subclass (a representation of your own needs no entry)."""

from __future__ import annotations

import importlib
from typing import TypeVar

from prise.actions.chunk_representation import ChunkRepresentation
from prise.actions.representation import ActionRepresentation

T = TypeVar("T")


class UnknownRepresentationError(ValueError):
    """A ``representation`` that names no registered representation nor a subclass's class path."""


REPRESENTATIONS: dict[str, str] = {
    "prise": "prise.actions.prise.representation.PriseRepresentation",
}

# Chunk representations (`ChunkRepresentation`: an H-step chunk <-> several tokens).
CHUNK_REPRESENTATIONS: dict[str, str] = {
    "fast": "prise.actions.fast.representation.FastRepresentation",
    "bins": "prise.actions.bins.representation.BinsRepresentation",
    "fsq": "prise.actions.fsq.representation.FsqRepresentation",
    "rvq": "prise.actions.rvq.representation.RvqRepresentation",
}


def _find_class(name: str, registry: dict[str, str], base: type[T], what: str) -> type[T]:
    path = registry.get(name, name)
    module, _, cls_name = path.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), cls_name) if module else None
    except (ImportError, AttributeError):
        cls = None
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise UnknownRepresentationError(
            f"{what} {name!r}: not one of {sorted(registry)} nor the class path of a {base.__name__} subclass"
        )
    return cls


def representation_class(name: str) -> type[ActionRepresentation]:
    """The `ActionRepresentation` subclass called ``name`` (registry name or class path)."""
    return _find_class(name, REPRESENTATIONS, ActionRepresentation, "representation")


def chunk_representation_class(name: str) -> type[ChunkRepresentation]:
    """The `ChunkRepresentation` subclass called ``name`` (registry name or class path)."""
    return _find_class(name, CHUNK_REPRESENTATIONS, ChunkRepresentation, "chunk representation")
