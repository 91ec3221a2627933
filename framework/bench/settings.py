"""What a benchmark run covers: its settings, the algorithm and shape specs, and the default
and paper tables they come from."""
from __future__ import annotations

from dataclasses import dataclass, field

from framework.config import group_options

# The paper's Table 6 (state dim, action dim); the default four span it.
PAPER_SHAPES = {"finger_spin": (9, 2), "fish_swim": (24, 5), "cheetah_run": (17, 6), "walker_walk": (24, 6),
                "quadruped_walk": (78, 12), "humanoid_stand": (67, 21), "dog_trot": (223, 38)}
DEFAULT_SHAPES = ("cheetah_run", "quadruped_walk", "humanoid_stand", "dog_trot")
QUICK_SHAPES = ("finger_spin", "cheetah_run")
DEFAULT_ALGOS = ("decqn", "revalued", "dac_ac[per_dimension]", "dac_ac[torso_heads]", "dac_ddpg")


@dataclass
class BenchSettings:
    algos: list = field(default_factory=lambda: list(DEFAULT_ALGOS))
    shapes: list = field(default_factory=lambda: list(DEFAULT_SHAPES))  # names or NAME=OBSxN
    dtype: str = "fp32"              # fp32 | bf16 (autocast)
    compile: bool = False
    threads: int | None = None       # torch intra-op threads; None keeps torch's default
    repeats: int = 5
    min_time: float = 0.5            # seconds per timed repeat, at least
    batch: int = 256
    ensemble: int = 10
    hidden: int | None = None        # critic and actor hidden width; None keeps the config's (256)
    layers: int | None = None        # critic and actor hidden layers; None keeps the config's (3)
    bins: int = 3
    overrides: list = field(default_factory=list)  # extra config overrides for every row
    device: str = "auto"
    baseline: bool = True
    pair: str | None = None          # an algo spec timed beside every other row (alternating): time ratios to it
    reference: bool = False          # time the published REValueD update's structure beside DecQN_N / REValueD rows
    allocator: str = "tuned"         # tuned | default
    thp: bool = False                # THP_MEM_ALLOC_ENABLE=1 (torch's huge-page allocations; set before torch starts)
    overhead: bool = True
    overhead_algos: list = field(default_factory=lambda: ["decqn"])
    overhead_steps: int = 300
    overhead_warmup: int = 300
    gemm_n: int = 2048               # the peak GEMM's largest size (it stops lower where a dtype runs slowly)
    gemm_repeats: int = 5
    max_update_s: float = 60.0       # a row whose first update (after compilation) takes longer is skipped
    drift_updates: int = 0
    profile: bool = False            # one profiled actor cycle per row: where the time goes
    n_batches: int = 4
    seed: int = 0
    quick: bool = False
    verbose: bool = True
    command: str | None = None       # the command line that ran, for the record


def quick_settings(**changes) -> BenchSettings:
    """--quick: small shapes, few short repeats, a smaller GEMM, no loop-overhead runs."""
    base = dict(shapes=list(QUICK_SHAPES), repeats=3, min_time=0.1, gemm_n=1024, gemm_repeats=3,
                overhead=False, quick=True)
    base.update(changes)
    return BenchSettings(**base)


@dataclass(frozen=True)
class AlgoSpec:
    name: str          # as given: "dac_ac[per_dimension]"
    preset: str        # "dac_ac"
    overrides: tuple   # ("algo=dac_ac", "critic.backbone=per_dimension")


def parse_algo(text: str) -> AlgoSpec:
    """`preset` or `preset[backbone]` or `preset[key=value,...]` (a bare word is a backbone)."""
    text = text.strip()
    preset, _, rest = text.partition("[")
    presets = group_options("algo")
    if preset not in presets:
        raise ValueError(f"unknown algo preset {preset!r} in {text!r}; known: {', '.join(presets)} "
                         "(--algos takes one spec per word: --algos decqn 'dac_ac[torso_heads]')")
    overrides = [f"algo={preset}"]
    if rest:
        if not rest.endswith("]"):
            raise ValueError(f"bad algo spec {text!r}: expected preset[backbone] or preset[key=value,...]")
        for item in filter(None, (p.strip() for p in rest[:-1].split(","))):
            overrides.append(item if "=" in item else f"critic.backbone={item}")
    return AlgoSpec(text, preset, tuple(overrides))


def parse_shape(text: str) -> tuple[str, int, int]:
    """`cheetah_run` (the paper's Table 6) or `NAME=OBSxN` (e.g. tiny=5x2), OBS and N positive integers."""
    if "=" in text:
        name, dims = text.split("=", 1)
        obs, sep, n = dims.lower().partition("x")
        if not name or not sep or not (obs.isdigit() and n.isdigit()) or int(obs) < 1 or int(n) < 1:
            raise ValueError(f"bad shape {text!r}: NAME=OBSxN with a name and positive integers OBS (state "
                             "size) and N (action dimensions), e.g. tiny=5x2")
        return name, int(obs), int(n)
    if text not in PAPER_SHAPES:
        raise ValueError(f"unknown shape {text!r}; known: {', '.join(PAPER_SHAPES)}; or give NAME=OBSxN")
    return (text, *PAPER_SHAPES[text])


def is_variant(settings: BenchSettings) -> bool:
    """bf16 or compilation: rows then time the fp32 eager agent too."""
    return settings.dtype != "fp32" or settings.compile
