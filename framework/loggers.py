"""Where a run's numbers and videos go besides its files: TensorBoard always, and the tracker `logger` names.

    python -m framework env=cheetah_run logger=wandb wandb.project=dac wandb.group=lr_sweep
    WANDB_MODE=offline python -m framework logger=wandb     # no network: wandb sync <run dir>/wandb/offline-run-*

`logger`: tensorboard (the default: only the run directory's own tb/) or wandb (tb/ and Weights & Biases,
`pip install -e ".[wandb]"`). A logger is one class registered in LOGGERS, built with the run's config,
directory and start, that records named scalars and videos (framework.interfaces.Logger, after TorchRL's
Logger): `log_scalars(values, step)`, `log_video(name, path, frames, fps, step)`, `close()`. The loggers
are siblings behind one fan-out (`Loggers`): the loop hands it every train.jsonl row, metrics.csv row and
evaluation video, and it gives each logger the same names (train/<column>, eval/<column>, eval/video), so
every logger records every column, a new one included. Loggers only record: a run computes the same with
any of them.

W&B: the run's resolved config (and its directory, as `run_dir`) is the W&B run's config; its id is kept
in `<run dir>/wandb_run_id`, so a resumed run continues the same W&B run. Rows go under `train/` and
`eval/` (metrics.csv's columns, eval_ dropped as in TensorBoard: eval/return_mean) against the W&B metric `step` (the run's step), so a resume that replays steps after its
checkpoint draws over them rather than being dropped as out of order. `wandb.mode` null leaves the
mode to W&B (WANDB_MODE, else online); the files go to `<run dir>/wandb/`. A study's trials
(python -m ablations ... logger=wandb) share the group named after the study.
"""
from __future__ import annotations

import importlib.util
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from framework.errors import ConfigError
from framework.interfaces import Logger
from framework.keys import key, one_of, optional, piece_keys, text
from framework.registry import LOGGERS
from framework.results import RunDir, atomic_write_text
from framework.video import tensorboard_video



@piece_keys("wandb")
@dataclass
class WandbKeys:
    project: str = key("dac-framework", text)
    entity: object = key(None, optional(text))  # null: the W&B account's default entity
    group: object = key(None, optional(text))   # null: none (a study's trials: the study's name)
    mode: object = key(None, optional(one_of("online", "offline", "disabled")))  # null: WANDB_MODE, else online


def check_logger(key_path: str, value) -> None:
    """`logger` names a registered logger whose package is installed (a ConfigError saying what to install)."""
    cls = LOGGERS.get(value) if isinstance(value, str) else None
    if cls is None:
        raise ConfigError(f"{key_path} must be one of {', '.join(LOGGERS.names())}, got {value!r}")
    missing = [m for m in getattr(cls, "requires", ()) if importlib.util.find_spec(m) is None]
    if missing:
        raise ConfigError(f"{key_path}={value} needs the {', '.join(missing)} package: {cls.install}")


class Loggers:
    """The run's loggers behind one door, each sent the same names and values: every train.jsonl row
    as train/<column>, every metrics.csv row as eval/<column> (eval_ dropped: eval/return_mean), every
    video as eval/video. The names come from the rows, so a column a piece adds reaches every logger
    with no edit here or in them."""

    def __init__(self, loggers: list[Logger]):
        self.loggers = loggers

    def _scalars(self, values: dict, step: int) -> None:
        for logger in self.loggers:
            logger.log_scalars(values, step)

    def train(self, row: dict, step: int) -> None:
        self._scalars({f"train/{k}": v for k, v in row.items() if k != "step"}, step)

    def evaluation(self, row: dict, step: int) -> None:
        self._scalars({f"eval/{k.removeprefix('eval_')}": v for k, v in row.items() if k != "step"}, step)

    def video(self, path: Path, frames: np.ndarray, fps: float, step: int) -> None:
        for logger in self.loggers:
            logger.log_video("eval/video", path, frames, fps, step)

    def close(self) -> None:
        """Close every logger, each even where one before it fails (then its error is raised)."""
        errors = []
        for logger in self.loggers:
            try:
                logger.close()
            except Exception as e:  # noqa: BLE001  (the others still flush their files)
                errors.append(e)
        if errors:
            raise errors[0]


@LOGGERS.register("tensorboard")
class TensorBoard:
    """tb/: every scalar, and each video as an animated GIF (framework.video.tensorboard_video)."""

    def __init__(self, cfg, run: RunDir, resume: bool, step: int):
        from torch.utils.tensorboard import SummaryWriter  # slow to import: only once a run starts

        self.writer = SummaryWriter(str(run.tensorboard), purge_step=step if resume else None)

    def log_scalars(self, values: dict[str, float], step: int) -> None:
        for name, value in values.items():
            self.writer.add_scalar(name, value, step)

    def log_video(self, name: str, path: Path, frames: np.ndarray, fps: float, step: int) -> None:
        self.writer.file_writer.add_summary(tensorboard_video(name, frames, fps, step), step)

    def close(self) -> None:
        self.writer.close()


@LOGGERS.register("wandb")
class WandB:
    """A W&B run: the config, every scalar and the videos (the files themselves)."""
    requires = ("wandb",)
    install = "pip install -e \".[wandb]\" (or pip install wandb)"

    def __init__(self, cfg, run: RunDir, resume: bool, step: int):
        import wandb

        self._wandb = wandb
        # A fresh run's directory holds no id (RunDir.clear removes it with the results), so an id on
        # disk is this run's: after a resume, or a second train() continuing in memory.
        id_file = run.wandb_id
        run_id = id_file.read_text().strip() if id_file.is_file() else uuid.uuid4().hex[:12]
        atomic_write_text(id_file, run_id + "\n")
        config = OmegaConf.to_container(cfg, resolve=True)
        w = cfg.wandb
        self.run = wandb.init(project=w.project, entity=w.entity, group=w.group, mode=w.mode, id=run_id,
                              resume="allow", dir=str(run.path), name=run.path.name, reinit="create_new",
                              config={**config, "run_dir": str(run.path.absolute())},
                              settings=wandb.Settings(console="off", quiet=True))
        self.run.define_metric("step")
        self.run.define_metric("*", step_metric="step")

    def log_scalars(self, values: dict[str, float], step: int) -> None:
        self.run.log({"step": step, **values})

    def log_video(self, name: str, path: Path, frames: np.ndarray, fps: float, step: int) -> None:
        self.run.log({"step": step, name: self._wandb.Video(str(path), format=path.suffix.lstrip("."))})

    def close(self) -> None:
        self.run.finish()


ALWAYS = "tensorboard"  # every run's tb/, whichever tracker `logger` adds


def open_logger(cfg, run: RunDir, resume: bool, step: int) -> Loggers:
    """The run's loggers for a run starting (or resuming) at `step`: TensorBoard, and the tracker
    `cfg.logger` names where it names another."""
    names = [ALWAYS] + ([cfg.logger] if cfg.logger != ALWAYS else [])
    return Loggers([LOGGERS.get(name)(cfg, run, resume, step) for name in names])
