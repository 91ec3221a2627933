"""`python -m framework.bench` (the options: framework.bench.cli)."""
import sys

from framework.bench.cli import main

if __name__ == "__main__":
    sys.exit(main())
