"""The tasks the trainer supports, known without importing the simulator.

The workflow's parse step checks a config's env id, and it runs where only Snakemake and a
few pure-Python packages may be installed (a cluster's login node, a `--sdm conda`
driver), so the list is written out here; `tests/test_environment.py` checks that it is
exactly the sparse-reward Fetch tasks the installed gymnasium-robotics registers.
"""

from __future__ import annotations

from bonus_her.common.errors import UserError

# The study's stages need the sparse reward (0 at the goal, -1 elsewhere), so the Dense
# variants are left out; the -v1 ids need mujoco-py, which is not installed.
SUPPORTED_ENV_IDS = ("FetchPickAndPlace-v4", "FetchPush-v4", "FetchReach-v4", "FetchSlide-v4")
# (observation, goal, action) sizes of each task, for sizing a run's memory and disk before it
# starts; tests/test_environment.py compares them with the envs.
TASK_DIMENSIONS = {
    "FetchPickAndPlace-v4": (25, 3, 4),
    "FetchPush-v4": (25, 3, 4),
    "FetchReach-v4": (10, 3, 4),
    "FetchSlide-v4": (25, 3, 4),
}


def check_env_id(env_id: object) -> str:
    """The id itself if the trainer supports it, else a UserError naming it and the allowed ids."""
    if env_id in SUPPORTED_ENV_IDS:
        return str(env_id)
    raise UserError(f"env id {env_id!r} is not a supported sparse-reward Fetch task; "
                    f"allowed: {', '.join(SUPPORTED_ENV_IDS)}")
