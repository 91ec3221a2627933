"""python -m framework.datasets list [data_path=DIR]
   python -m framework.datasets make env=<task> level=<level> [transitions=N] [key=value ...]

Bad input: one line on stderr, exit status 2, before any work (framework/datasets/README.md)."""
from __future__ import annotations

import sys

from framework import arguments, keys
from framework.datasets import store
from framework.datasets.make import make, parse_args
from framework.errors import ConfigError, asks_for_help, print_error

USAGE = __doc__.split("\n\n")[0]


def list_command(argv: list[str]) -> None:
    try:
        given, _ = arguments.parse(argv, {"data_path": keys.text})
    except ConfigError as e:
        raise ConfigError(f"list: {e}") from None
    root = store.data_root(given.get("data_path"))
    rows = store.list_datasets(root)
    print(f"datasets in {root}: {len(rows)}")
    if not rows:
        where = "" if given.get("data_path") is None else f" data_path={given['data_path']}"
        print(f"make one with: python -m framework.datasets make env=<task> level=<level>{where} "
              "(e.g. env=cartpole_swingup level=expert; levels and budgets: framework/datasets/README.md)")
    else:
        columns = ["id", "env", "level", "transitions", "episodes", "MiB", "ref_min_score", "ref_max_score"]
        table = [[("" if r.get(c) is None else f"{r[c]:.2f}" if isinstance(r.get(c), float) and c.startswith("ref")
                   else str(r[c])) for c in columns] for r in rows]
        widths = [max(len(c), *(len(t[i]) for t in table)) for i, c in enumerate(columns)]
        for line in [columns, *table]:
            print("  ".join(v.ljust(w) for v, w in zip(line, widths)).rstrip())


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if asks_for_help(argv):
        print(__doc__.strip())
        return 0
    try:
        if not argv or argv[0] not in ("list", "make"):
            raise ConfigError(f"usage: {USAGE.splitlines()[0]} | ... make env=<task> level=<level> ...")
        if argv[0] == "list":
            list_command(argv[1:])
        else:
            make(*parse_args(argv[1:]))
    except ConfigError as e:
        print_error(e)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
