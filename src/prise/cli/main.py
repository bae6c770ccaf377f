"""`prise SUBCOMMAND`: one entry for training (LightningCLI) and the tools that work on checkpoints.

Each subcommand's module is imported only when it runs, so ``prise --help`` and the light tools
do not pay for importing Lightning.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

import prise.core.phase_clock  # noqa: F401  (before anything heavy: its clock starts about with the process)

# name -> (module with `main(argv) -> int`, one line for `prise --help`)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "fit": ("prise.cli.fit", "train a model from a config (stage I + II, stage III, BC, ACT)"),
    "validate": ("prise.cli.fit", "run the validation loop of a config or checkpoint"),
    "test": ("prise.cli.fit", "run the test loop of a config or checkpoint"),
    "eval": ("prise.cli.eval", "roll out any checkpoint in its simulator, from the checkpoint alone"),
    "export": ("prise.cli.export", "a checkpoint's policy as a Hub-ready folder (safetensors, no pickle)"),
    "tokenize": ("prise.cli.tokenize", "stage II (BPE) on a finished stage-I checkpoint, another |V|"),
    "diagnose": (
        "prise.cli.diagnose",
        "why a skill-token policy succeeds or fails, on its demos and rollouts",
    ),
}
LIGHTNING = ("fit", "validate", "test")


def usage() -> str:
    """`prise --help`: every subcommand with one line, and where to read more."""
    width = max(map(len, SUBCOMMANDS))
    rows = "\n".join(f"  {name:<{width}}  {line}" for name, (_, line) in SUBCOMMANDS.items())
    return (
        "usage: prise SUBCOMMAND [options]\n\n"
        f"subcommands:\n{rows}\n\n"
        "  prise SUBCOMMAND --help      the options of one subcommand\n"
        "  prise fit --config configs/libero90.yaml --print_config   a config, fully resolved\n"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Dispatch ``argv`` (default: the command line) to its subcommand."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(usage(), end="")
        return 0 if args else 2
    name = args[0]
    if name not in SUBCOMMANDS:
        print(f"{usage()}\nprise: error: unknown subcommand {name!r}", file=sys.stderr)
        return 2
    module = importlib.import_module(SUBCOMMANDS[name][0])
    if name in LIGHTNING:  # LightningCLI reads sys.argv itself (and warns when handed a list)
        return module.run(None if argv is None else args)
    return module.main(args[1:])


if __name__ == "__main__":
    sys.exit(main())
