"""``python -m gprcli.train`` and ``torchrun -m gprcli.train``: ``gpr train`` with the same options."""

import sys

from gprcli.cli import app

app(["train", *sys.argv[1:]])
