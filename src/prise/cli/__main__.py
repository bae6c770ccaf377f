"""``python -m prise.cli SUBCOMMAND ...`` (torchrun, SLURM): the same as the `prise` command."""

import sys

from prise.cli.main import main

sys.exit(main())
