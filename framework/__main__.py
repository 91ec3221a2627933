"""`python -m framework ...`: compose the config, build the pieces, run (see framework/cli.py)."""
from framework.cli import main

main()
