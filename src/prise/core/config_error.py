"""A setting the user gave that cannot work, found where it enters (a module's, datamodule's or
callback's ``__init__``, or the start of fit), before any work: the message names the option and
what was expected, and `prise` prints it as one ``prise: error:`` line."""

from __future__ import annotations


class ConfigError(ValueError):
    """A user-fixable setting; the message names the option (``data.init_args.future``) and what
    it should be."""
