"""The files a training writes and everything else reads: arrays in a format that cannot
carry code (`tensorfile`), resumable checkpoints, the trained-model file, and the names,
columns and keys of a run's output files (`run_files`).

May import `bonus_her.common`, `bonus_her.study` and `bonus_her.agent`."""
