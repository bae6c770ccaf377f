"""Action representations by name: a policy's ``representation`` option is a name here or the class
path of any `ActionRepresentation` subclass (a representation of your own needs no entry)."""

from __future__ import annotations

import importlib

from prise.actions.representation import ActionRepresentation


class UnknownRepresentationError(ValueError):
    """A ``representation`` that names no registered representation nor a subclass's class path."""


REPRESENTATIONS: dict[str, str] = {
    "prise": "prise.actions.prise.representation.PriseRepresentation",
}


def representation_class(name: str) -> type[ActionRepresentation]:
    """The `ActionRepresentation` subclass called ``name`` (registry name or class path)."""
    path = REPRESENTATIONS.get(name, name)
    module, _, cls_name = path.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), cls_name) if module else None
    except (ImportError, AttributeError):
        cls = None
    if not (isinstance(cls, type) and issubclass(cls, ActionRepresentation)):
        raise UnknownRepresentationError(
            f"representation {name!r}: not one of {sorted(REPRESENTATIONS)} nor the class path of an "
            "ActionRepresentation subclass"
        )
    return cls
