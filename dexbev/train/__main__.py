"""``python -m dexbev.train``: see ``dexbev.train.cli``."""

import os

from dexbev.cli import run_cli
from dexbev.train.cli import main

if __name__ == "__main__":
    os.environ.setdefault("WANDB_MODE", "offline")
    raise SystemExit(run_cli(main))
