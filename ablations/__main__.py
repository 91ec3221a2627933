"""python -m ablations study=<name> [key=value ...]   |   python -m ablations show <study dir>"""
from __future__ import annotations

import sys
from pathlib import Path

import optuna

from ablations import _framework, driver, plots, report
from ablations.spec import WHERE_KEYS_ARE, build, load_yaml, study_names
from ablations.storage import HeartbeatJournalStorage
from framework.api import ConfigError, asks_for_help, print_error

USAGE = "usage: python -m ablations study=<name> [key=value ...]  |  python -m ablations show <study dir>"


def usage() -> str:
    """The usage line, the studies (ablations/conf/study/*.yaml) with their descriptions, and the keys."""
    studies = [f"  {name:<20} {load_yaml(name)[1].get('description', '')}" for name in study_names()]
    return "\n".join([USAGE, "", "studies:", *studies, "", WHERE_KEYS_ARE,
                      "e.g. python -m ablations study=context_size env=cheetah_run scale=smoke dry_run=true"])


def show(study_dir: Path, draw: bool = True) -> None:
    if not (study_dir / report.TRIALS_CSV).is_file():
        raise ConfigError(f"show: {study_dir} has no {report.TRIALS_CSV}; pass a study directory")
    meta, frame = report.read(study_dir)
    keys = meta["space_keys"]
    counts = frame.drop_duplicates("trial")["state"].value_counts().to_dict()
    print(f"{meta['study']} on {meta['env']} ({meta['scale']}), storage {meta['storage']}: "
          + ", ".join(f"{n} {state.lower()}" for state, n in counts.items()))
    print(report.format_summary(report.summary(frame, keys), keys))
    if not draw:
        return
    study = None
    if (study_dir / "journal.log").is_file():
        study = optuna.load_study(study_name=meta["name"], storage=HeartbeatJournalStorage(study_dir / "journal.log", 30))
    for path in plots.draw(study_dir, study):
        print(f"wrote {path}")


def main(argv: list[str]) -> int:
    worker = "--worker" in argv  # a process started by workers=N: join the study its parent checked, and work
    args = [a for a in argv if a != "--worker"]
    try:
        if not args or asks_for_help(args):
            print(usage() if args else USAGE)
            return 0 if args else 2
        if args[:1] == ["show"]:
            if len(args) != 2:
                raise ConfigError(USAGE)
            show(Path(args[1]))
            return 0
        path = driver.run(build(args, check=not worker), args, worker=worker)
    except ConfigError as e:
        print_error(e)
        return 2
    except driver.Interrupted:
        print("interrupted; rerun the same command to resume the study", file=sys.stderr)
        return 130
    except driver.WorkersFailed as e:
        print_error(e)
        return 1
    except _framework.Preempted as e:  # a worker's run was checkpointed on a scheduler's signal
        requeued = _framework.slurm.requeue_if_warned(e.signal)
        print(f"{e}{'; job requeued' if requeued else ''}", file=sys.stderr)
        return _framework.EXIT_PREEMPTED
    if not worker and "dry_run=true" not in args:
        show(path, draw=False)  # the run drew the plots
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
