"""The learning agent, as in OpenAI baselines' `her`: the bonus reward rule, HER's `future`
sampler, the episode replay buffer that applies the bonus at replay time, the running
normalisers, the actor and critic networks and the DDPG update.

May import `bonus_her.common` and `bonus_her.study` (a cell, the training settings)."""
