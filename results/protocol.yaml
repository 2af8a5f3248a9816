# TrainConfig defaults for the protocol sweep (docs/results/README.md has the commands).
# Everything else is the paper's setting (rc_bullet/config.py: TrainConfig, PPOConfig).
eval_every: 25000
