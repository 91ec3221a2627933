# Root config. Presets in algo/ only compose pieces; every key here can be set on the command
# line, e.g. `python -m framework algo=revalued env=cheetah_run seed=3 critic.layer_norm=false`.
defaults:
  - _self_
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
compile: false         # torch.compile the critic, target critic and actor (the first updates compile:
                       # tens of seconds on a CPU). Template agents only.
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
progress: true           # progress bar on stderr
resume: null             # a run directory: continue it from its checkpoint
dataset: null            # offline: a dataset id (python -m framework.datasets list) or a Minari dataset directory;
                         # batches come from it, total_steps and eval_every count gradient steps
offline:
  data_path: null        # where dataset ids live; null: $MINARI_DATASETS_PATH, else Minari's ~/.minari/datasets
  normalise_states: true # Beeson: states (dataset and evaluation) normalised by the dataset's mean and std + 1e-3
overwrite: false         # a fresh run into a run directory that holds results replaces them (else refused)
out_dir: ${hydra:runtime.output_dir}

critic:
  ensemble: 10         # K members, batched
  hidden: 256
  layers: 3
  layer_norm: true
  backbone: auto       # auto | shared | per_dimension | torso_heads (see framework/critic.py)
  lr: 1.0e-4
  tau: 1.0e-3          # Polyak target update rate
  grad_clip: 40.0      # global gradient-norm clip; null disables
  loss_mode: joint     # joint (Huber on mean_i TD, DecQN) | per_dimension (Algorithm 1)
  head_hidden: auto    # torso_heads: units of each (member, dimension) head; auto = max(16, ceil(hidden / N))

actor:
  rule: none           # none (greedy on utilities) | imitation (DAC-AC) | gumbel (DAC-DDPG)
  hidden: 256
  layers: 3
  lr: 1.0e-4
  imitation_tau: 0.0   # imitation: 0 = hard argmax labels; > 0 = soft labels softmax(Q / tau)
  label_others: sample # imitation: the others' actions the labels best-respond to: a sample | the actor's argmax
                       # (greedy: walker better on 3 seeds, finger-spin and cheetah-run worse on 2; framework/bench/README.md)
  gumbel_temperature: 1.0  # gumbel: Gumbel-softmax temperature (not given by the paper; MADDPG's code uses 1)
  gumbel_hard: false   # gumbel: one-hot sample forward, soft gradient (straight-through); false: soft (MADDPG's code)
  gumbel_own_output: all  # gumbel, C_i holding i (full): the loss reads all of Q_i's outputs weighted by the
                          # sample | sampled: only the output at the sampled bin, the one trained for that input
  gumbel_q_scale: raw  # gumbel: the critics' term as it is | mean_abs: over its detached batch mean |value|
                       # (TD3+BC's normalisation: a BC term's lambda then means the same on every task)
  best_response_rounds: 2  # none with a conditioning set: best-response passes to find the greedy joint action
  behaviour: sample    # actor rules: explore around a sample of the actor | its argmax (greedy) | the critic's greedy action (critic); epsilon on top
  behaviour_temperature: 1.0  # actor rules, behaviour=sample: sample from softmax(logits / T)
  next_actions: sample # actor rules: the others' next actions in the targets: a sample | the argmax (greedy)
  own_next_value: max  # actor rules, C_i holding i (full): bootstrap from max_b Qbar_i(s', a')[b] (Algorithm 1)
                       # | picked: Qbar_i(s', a')[a'_i], the only output trained for that input (MADDPG)
actor_freq: 2          # critic updates per actor update (paper: 2)

explore:
  epsilon_start: 1.0
  epsilon_min: 0.05
  epsilon_decay: 0.99995   # multiplied in every env step

extra_losses: []       # registered loss terms, e.g. [revalued]; each adds to the critic or the actor loss
revalued:
  beta: 0.5            # weight of the REValueD regulariser (the paper's value is not public; a guess)
# Offline pieces (framework/rules/{bc,cql,iql}.py; framework/datasets/README.md).
bc:
  weight: null         # lambda of lambda * CE(pi(.|s), a_D); null: the paper's Table 5 for dac_ac_bc / dac_ddpg_bc
                       # by task and dataset level (0.5 / 0.07 where it lists none)
cql:
  alpha: 0.25          # weight of DecQN-CQL's per-dimension penalty (Beeson et al. 2024, DMC)
iql:
  expectile: 0.5       # tau of V(s)'s expectile loss (Beeson, DMC)
  temperature: 1.0     # lambda in the extraction argmax_b [U_i(s, b) / lambda + log pi_BC,i(b|s)] (Beeson)
  hidden: 512          # V(s): iql.layers ReLU layers of iql.hidden (Beeson: 2x512)
  layers: 2
# Continuous baselines (agent=td3 / agent=sac). They also read critic.{ensemble,hidden,layers,
# layer_norm,lr,tau,grad_clip}, actor.{hidden,layers,lr} and actor_freq; actions in normalised units.
td3:
  explore_noise: 0.1   # std of the Gaussian exploration noise
  policy_noise: 0.2    # target policy smoothing: std of the noise on mu'(s')
  noise_clip: 0.5      # ... clipped to [-noise_clip, noise_clip]
sac:
  init_alpha: 1.0      # initial entropy temperature
  alpha_lr: 3.0e-4     # Adam learning rate of log alpha
  target_entropy: null # null: -|A| (minus the number of action dimensions)
  log_std_min: -5.0    # the actor's log-std is squashed smoothly into [log_std_min, log_std_max]
  log_std_max: 2.0

hydra:
  run:
    dir: runs/${now:%Y-%m-%d_%H-%M-%S}_${hydra:runtime.choices.algo}_${hydra:runtime.choices.env}_s${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra:runtime.choices.algo}_${hydra:runtime.choices.env}_s${seed}
  job:
    chdir: false
