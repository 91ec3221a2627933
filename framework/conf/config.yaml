# Root config. Presets in algo/ only compose pieces; every key here can be set on the command
# line, e.g. `python -m framework algo=revalued env=cheetah_run seed=3 critic.layer_norm=false`.
defaults:
  - _self_
  - pieces   # every piece's own keys, declared beside its code (framework/keys.py)
  - env: finger_spin
  - strategy: empty
  - algo: dac_ac   # last: a preset overrides the defaults above

algo: ???              # set by the preset: its name, recorded in config.yaml and the results
agent: template        # set by the preset: the agent kind: template (Algorithm 1, discrete) | td3 | sac
action_space: discrete # set by the preset: discrete (bin indices) | continuous ([-1, 1]^N, rescaled to env bounds)
seed: 0
k: 0                   # |C_i| (excluding i) for strategies that take a size: knn, kinematic, random
show_mask: false       # print each dimension's conditioning set C_i and exit
device: auto           # auto | cpu | cuda
threads: null          # torch CPU threads; null keeps torch's default (one per core)
precision: fp32        # fp32 | bf16 | auto: the update's network passes under bf16 autocast (matmuls in bf16;
                       # weights, gradients, Adam and the losses stay fp32). Template agents only. auto: bf16
                       # where bf16 matmuls are native (AMX / AVX512_BF16 CPUs, CUDA >= 8.0), else fp32
precision_force: false # precision=bf16 on a device without native bf16 matmuls (tens of times slower): run it anyway
compile: auto          # true | false | auto: torch.compile the critic, target critic and actor (the first
                       # updates compile: tens of seconds on a CPU). auto: on for runs of at least 20k
                       # updates where a compiler is found, off for shorter ones. Template agents only.
total_steps: 1000000   # environment steps
eval_every: 10000      # environment steps between evaluations (paper: 10k)
eval_episodes: 10      # greedy episodes per evaluation (paper: 10)
warmup_steps: 5000     # uniformly random actions before learning starts
updates_per_step: 1.0  # gradient updates per environment step; fractions allowed (0.25 = one per 4 steps)
batch_size: 256
gamma: 0.99
n_step: 3
replay_capacity: 250000
checkpoint_every: 50000  # env steps; the checkpoint is written at the next episode end
log_every: 1000          # env steps between train.jsonl / TensorBoard rows
video_every: 0           # film the first episode of every N-th evaluation (videos/, TensorBoard); 0: off. video.*: framework/video.py
logger: tensorboard      # tensorboard (tb/ only) | wandb (tb/ and Weights & Biases; wandb.*): framework/loggers.py
progress: true           # progress bar on stderr
resume: null             # a run directory: continue it from its checkpoint
dataset: null            # offline: a dataset id (python -m framework.datasets list) or a Minari dataset directory;
                         # batches come from it, total_steps and eval_every count gradient steps
overwrite: false         # a fresh run into a run directory that holds results replaces them (else refused)
out_dir: ${hydra:runtime.output_dir}

critic:
  ensemble: 10         # K members, batched
  hidden: 256
  layers: 3
  layer_norm: true
  lr: 1.0e-4
  tau: 1.0e-3          # Polyak target update rate
  grad_clip: 40.0      # global gradient-norm clip; null disables

actor:
  rule: none           # none (greedy on utilities) | imitation (DAC-AC) | gumbel (DAC-DDPG)
  hidden: 256
  layers: 3
  lr: 1.0e-4
actor_freq: 2          # critic updates per actor update (paper: 2)

explore:
  epsilon_start: 1.0
  epsilon_min: 0.05
  epsilon_decay: 0.99995   # multiplied in every env step

extra_losses: []       # registered loss terms, e.g. [revalued]; each adds to the critic or the actor loss
# The keys of the pieces (critic.backbone, actor.imitation_tau, revalued.beta, cql.alpha, td3.*, ...)
# are declared beside their code: framework/critic.py, framework/rules/, framework/losses/, framework/agents/.

hydra:
  run:
    # <algo>_<strategy>[_k<k>]_<env or gym id>_s<seed> (framework/naming.py)
    dir: runs/${now:%Y-%m-%d_%H-%M-%S}_${run_label:${hydra:runtime.choices.algo},${hydra:runtime.choices.strategy}}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${run_label:${hydra:runtime.choices.algo},${hydra:runtime.choices.strategy}}
  job:
    chdir: false
  help:
    app_name: python -m framework
    header: |
      python -m framework [key=value ...]: one training run (-m: a sweep, every job checked first).
      The algorithms are presets (algo=), the pieces groups (strategy=, env=); show_mask=true prints
      each dimension's C_i and runs nothing; resume=<run dir> continues a run. Every key, its default
      and what it allows: docs/reference/config.md. Start at README.md.
    footer: |-
      A misspelt key or a bad value is one line naming the key (exit 2), before any work.
