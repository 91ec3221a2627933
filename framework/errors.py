"""The one exception the command line turns into one line per problem, and the gathering of several."""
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
