task: cluttered-shelf
method: rc-release
failures: /work/runs/clrel400/failures/cluttered-shelf
timesteps: 400000
seed: 0
eval_every: 25000
checkpoint_every: 50000
torch_threads: 1
max_worlds: 48
env:
  step: 0.02
  turn: 1.5707963267948966
  primitive_steps: 10
  max_primitives: 10
  rlr_max_primitives: 100
ppo:
  n_envs: 10
  n_steps: 12
  batch_size: 60
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  net_arch:
  - 256
  - 256
  activation: tanh
lazy:
  precision: 0.95
  real_prob: 0.2
  min_samples: 50
  min_class: 20
  holdout: 0.2
  min_predicted: 5
  threshold_z: 1.0
  n_estimators: 50
  num_leaves: 7
  learning_rate: 0.1
  min_child_samples: 10
