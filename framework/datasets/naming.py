"""Dataset ids: `<env>-<level>-v<version>`, e.g. `cheetah_run-medium-v0` (Minari's `name-version` form)."""
from __future__ import annotations

import re
from pathlib import PurePath

LEVELS = ("random", "medium", "expert", "medium-expert", "random-medium-expert")
_ID = re.compile(r"^(?P<env>[a-z0-9_]+)-(?P<level>[a-z-]+)-v(?P<version>\d+)$")


def dataset_id(env_name: str, level: str, version: int = 0) -> str:
    """`<env>-<level>-v<version>`, the id `dataset=` takes (cheetah_run-medium-v0)."""
    return f"{env_name}-{level}-v{version}"


def parse_dataset_id(name: str) -> tuple[str, str] | None:
    """(env, level) of a dataset id (or of the last part of a path that is one); None when it is not
    of this framework's form (any other Minari dataset)."""
    match = _ID.match(PurePath(str(name)).name)
    if match is None or match["level"] not in LEVELS:
        return None
    return match["env"], match["level"]


def env_name(env_cfg) -> str:
    """The name a dataset id uses for an env config: `<domain>_<task>` for dm_control, the gym id otherwise."""
    if env_cfg.suite == "dmc":
        return f"{env_cfg.domain}_{env_cfg.task}"
    return re.sub(r"[^a-z0-9_]", "_", str(env_cfg.id).lower())
