"""What every command does with its input: bad input is one `error:` line per problem (ConfigError,
exit code 2; Problems gathers several), and -h or --help prints its usage (exit code 0)."""
from __future__ import annotations

import sys
from contextlib import contextmanager


class ConfigError(ValueError):
    """Bad user input (config key, value, env id, checkpoint): reported as one line per problem, exit code 2.
    Usually one problem; `Problems` raises several independent ones together."""

    def __init__(self, *problems: str):
        super().__init__("\n".join(problems))
        self.problems = problems


class Problems:
    """Independent checks each run to the end, their ConfigErrors raised together: wrap each check in
    `with problems.check():`, then `problems.raise_any()` (a problem said twice is kept once)."""

    def __init__(self):
        self.found: list[str] = []

    @contextmanager
    def check(self):
        try:
            yield
        except ConfigError as e:
            self.found += [p for p in (e.problems or (str(e),)) if p not in self.found]

    def raise_any(self) -> None:
        if self.found:
            raise ConfigError(*self.found)


def print_error(error: Exception) -> None:
    """`error: <problem>` on stderr, a line per problem."""
    for line in str(error).splitlines() or [""]:
        print(f"error: {line}", file=sys.stderr)


def asks_for_help(argv) -> bool:
    """-h or --help among a command's arguments: it prints its usage and exits 0, whatever else is given."""
    return any(arg in ("-h", "--help") for arg in argv)
