"""`PriseArgumentParser`: argparse whose errors end like every `prise` tool's, in one line.

argparse prints the whole usage (up to 10 lines for `prise-study`) and then ``<prog>: error:``;
here the usage is left to ``--help`` and the line reads
``prise: error: argument --episodes: invalid int value: 'ten' (`prise eval --help` lists the options)``.
"""

from __future__ import annotations

import argparse
from typing import NoReturn


class PriseArgumentParser(argparse.ArgumentParser):
    """An `argparse.ArgumentParser` (same arguments) whose usage errors are one line, exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"prise: error: {message} (`{self.prog} --help` lists the options)\n")
