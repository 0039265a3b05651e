env_id: FetchPush-v4
horizon: 50
episodes: 160
n_workers: 8
n_cycles: 10
n_test_rollouts: 5
