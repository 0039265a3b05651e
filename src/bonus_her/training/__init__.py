"""Training and evaluation on the real gymnasium-robotics envs: seeded envs, lockstep
rollouts, the training loop of one cell (`train`), evaluation on test seeds, Fig. 1's
example episode, and what a run records about itself (provenance, progress display,
TensorBoard scalars).

May import every layer below it: `common`, `study`, `agent`, `files`."""
