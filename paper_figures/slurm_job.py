"""python -m paper_figures.slurm_job <jobs file>: one task of a figure's sbatch array
(common.launch_on_slurm). It runs entry SLURM_ARRAY_TASK_ID of the jobs file with the same skip /
resume / start as an in-process launch.

Stopped by a stopping signal (the run is checkpointed), it requeues its job after a time-limit
warning (framework.api.slurm) and exits with EXIT_PREEMPTED; the requeued task resumes the run.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from framework import api
from paper_figures import common


USAGE = "usage: python -m paper_figures.slurm_job <jobs file>, as a task of an sbatch array"


def main(argv: list[str]) -> int:
    if api.asks_for_help(argv):
        print(f"{USAGE}\n\n{__doc__.strip()}")
        return 0
    if len(argv) != 1 or "SLURM_ARRAY_TASK_ID" not in os.environ:
        print(USAGE, file=sys.stderr)
        return 2
    job = json.loads(Path(argv[0]).read_text())[int(os.environ["SLURM_ARRAY_TASK_ID"])]
    try:
        common.ensure_run(Path(job["run_dir"]), api.compose(job["overrides"]))
    except api.ConfigError as e:
        api.print_error(e)
        return 2
    except api.Stop as e:
        if e.code != api.EXIT_PREEMPTED:
            api.print_error(e)
            return e.code
        requeued = api.slurm.requeue_if_warned(e.signal)
        print(f"{e}{'; job requeued' if requeued else ''}", file=sys.stderr)
        return api.EXIT_PREEMPTED
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
