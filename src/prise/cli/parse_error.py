"""jsonargparse's report of a config it cannot parse, cut to the line that matters.

A wrong key or value reaches the user as 30-100 lines: the usage of every option, the Union's
subtypes, a Namespace dump. What they need is the option's path, what is wrong with it and where
the accepted options are listed: one ``prise: error: ...`` line (``PRISE_DEBUG=1`` keeps it all).
"""

from __future__ import annotations

import re

BOILERPLATE = (
    "Does not validate against any of the Union subtypes",
    "Subtypes:",
    "Errors:",
    "Given value",
    "Problem with given class_path",
    "Parser key",
    "Expected a <class 'NoneType'>",
    "Not a valid subclass of",
    "Subclass types expect one of",
    "Expected a <class 'dict'>",
)


def short_parse_error(text: str, command: str = "prise fit") -> str | None:
    """One line from jsonargparse's ``error:`` report in ``text`` (``None`` when there is none)."""
    lines = text.splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith("error: ")), None)
    if start is None:
        return None
    body = [lines[start].removeprefix("error: "), *lines[start + 1 :]]
    keys = re.findall(r'Parser key "([^"]+)"', "\n".join(body))
    classes = re.findall(r"given class_path '([^']+)'", "\n".join(body))
    stripped = [line.strip().removeprefix("- ") for line in body]
    details = [line for line in stripped if line and not any(line.startswith(b) for b in BOILERPLATE)]
    if not details:
        details = [body[0].strip()]
    where = ".".join(keys)
    where = f"{where}: " if where else ""
    of = f" ({classes[-1]})" if classes else ""
    return f"{where}{details[0]}{of}; `{command} --help` lists the options"
