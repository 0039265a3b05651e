"""A lean reset and step of gymnasium-robotics' Fetch envs that gives the same bits as theirs.

gymnasium-robotics builds the env (model, MjData, initial state) and defines the task (goal
sampling, reward, success); this module only drives it. Its step does what the env's own step
does (robot_env.BaseRobotEnv.step with fetch_env.MujocoFetchEnv's methods) in the same order
and with the same floating-point operations on the same arrays, but looks every site, joint
and actuator up once instead of by name on every call, and builds the observation without
the per-joint lists of robot_get_obs. Its reset seeds the env's own np_random and calls the
env's own _reset_sim and _sample_goal, so it draws the same numbers in the same order.

Both spend most of a step in its 20 mj_step calls; what the lean step saves is the Python
around them: it ran 1.62x as many steps per CPU second as env.step on FetchPush-v4
(bench/throughput.py, validation/lean_step/throughput.json).

The lean step is verified against gymnasium-robotics' code as installed when it was written:
`mirrored_sources_sha256` hashes the files it mirrors, and `make` falls back to the env's own
step wherever they differ (tests/test_lean_fetch.py pins the hash and checks the bits).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import sys
from functools import cache
from pathlib import Path

import mujoco
import numpy as np

# gymnasium-robotics prints a notice about the Adroit envs on import; it does not concern Fetch.
with contextlib.redirect_stderr(io.StringIO()):
    import gymnasium_robotics
from gymnasium_robotics.core import GoalEnv
from gymnasium_robotics.envs.fetch.fetch_env import MujocoFetchEnv
from gymnasium_robotics.utils import rotations

# gymnasium-robotics' files whose code the lean step repeats or calls (relative to the
# package), and the sha256 of them all, in this order, when their bits were checked
# (gymnasium-robotics 1.4.2). The assets are not here: both paths step the same model.
MIRRORED_SOURCES = (
    "core.py",
    "envs/robot_env.py",
    "envs/fetch/fetch_env.py",
    "envs/fetch/reach.py",
    "envs/fetch/push.py",
    "envs/fetch/slide.py",
    "envs/fetch/pick_and_place.py",
    "utils/mujoco_utils.py",
    "utils/rotations.py",
)
VERIFIED_SOURCES_SHA256 = "216cb0b1ff19413538f9526dbbae988597949d323ce1aada3848c5bfc8dbff1e"

# _set_action's fixed end-effector rotation, added to the mocap quaternion every step.
_ROTATION_DELTA = np.array([1.0, 0.0, 1.0, 0.0])
# _set_action's scale of the position action: the most the mocap moves in one step (metres).
_POSITION_SCALE = 0.05


def mirrored_sources_sha256() -> str:
    """The sha256 of the installed gymnasium-robotics files in MIRRORED_SOURCES."""
    root = Path(gymnasium_robotics.__file__).parent
    digest = hashlib.sha256()
    for name in MIRRORED_SOURCES:
        digest.update(name.encode() + b"\0" + (root / name).read_bytes() + b"\0")
    return digest.hexdigest()


@cache
def lean_step_verified() -> bool:
    """Whether the installed gymnasium-robotics is the code the lean step was checked against;
    says once on stderr when it is not (the env's own step is used then)."""
    verified = mirrored_sources_sha256() == VERIFIED_SOURCES_SHA256
    if not verified:
        print(f"gymnasium-robotics {gymnasium_robotics.__version__}'s Fetch code is not the one the lean step was "
              "checked against: rollouts use the env's own step", file=sys.stderr)
    return verified


def _joint_address(model: mujoco.MjModel, name: str, address: np.ndarray) -> int:
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if joint == -1:
        raise ValueError(f"the model has no joint {name!r}")
    return int(address[joint])


def _site(model: mujoco.MjModel, name: str) -> int:
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if site == -1:
        raise ValueError(f"the model has no site {name!r}")
    return site


def _mocap_welds(model: mujoco.MjModel) -> list[tuple[int, int]]:
    """(mocap index, welded body) of every weld, in the model's order (reset_mocap2body_xpos)."""
    welds = []
    for kind, first, second in zip(model.eq_type, model.eq_obj1id, model.eq_obj2id):
        if kind != mujoco.mjtEq.mjEQ_WELD:
            continue
        if model.body_mocapid[first] != -1:
            welds.append((int(model.body_mocapid[first]), int(second)))
        else:
            welds.append((int(model.body_mocapid[second]), int(first)))
    return welds


class LeanFetchEnv:
    """A Fetch env's reset and step with the env's API (dict observations, 5-tuple steps) and
    its bits; everything else (spaces, compute_reward, the MjData) is the env's own."""

    def __init__(self, env: MujocoFetchEnv):
        if not isinstance(env, MujocoFetchEnv) or env.render_mode is not None:
            raise ValueError(f"the lean step drives an unwrapped, unrendered MujocoFetchEnv, not {env!r}")
        model = env.model
        if model.nmocap != 1 or model.nu not in (0, 2):
            raise ValueError(f"the lean step drives one mocap body and 0 or 2 gripper actuators, not {model.nmocap} "
                             f"and {model.nu}")
        self.env = env
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self.compute_reward = env.compute_reward
        self._model, self._data = model, env.data
        self._welds = _mocap_welds(model)
        self._grip = _site(model, "robot0:grip")
        self._object = _site(model, "object0") if env.has_object else None
        # robot_get_obs's joints are those named robot*, in the model's order; the observation
        # takes the last two (the fingers).
        robot_joints = [name for name in env._model_names.joint_names if name.startswith("robot")]
        fingers = robot_joints[-2:]
        self._finger_qpos = np.array([_joint_address(model, name, model.jnt_qposadr) for name in fingers])
        self._finger_qvel = np.array([_joint_address(model, name, model.jnt_dofadr) for name in fingers])
        # _step_callback pins a blocked gripper's fingers (left first, as there).
        self._blocked_fingers = [
            _joint_address(model, name, model.jnt_qposadr)
            for name in ("robot0:l_gripper_finger_joint", "robot0:r_gripper_finger_joint")
        ] if env.block_gripper else []
        # ctrl_set_action: a position actuator's control is its joint's qpos plus the action;
        # any other actuator's is the action.
        self._actuator_qpos = [
            int(model.jnt_qposadr[model.actuator_trnid[i, 0]]) if model.actuator_biastype[i] != 0 else None
            for i in range(model.nu)
        ]
        self._dt = env.n_substeps * model.opt.timestep
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    # --- gymnasium's API --------------------------------------------------------------
    def reset(self, *, seed: int | None = None) -> tuple[dict, dict]:
        """BaseRobotEnv.reset: seed the env's np_random, its _reset_sim, its _sample_goal."""
        env = self.env
        GoalEnv.reset(env, seed=seed)
        while not env._reset_sim():
            pass
        env.goal = env._sample_goal().copy()
        return self._observation(), {}

    def step(self, action: np.ndarray) -> tuple[dict, np.ndarray, bool, bool, dict]:
        """BaseRobotEnv.step: clip, set the action, 20 substeps, the step callback, observe."""
        env, model, data = self.env, self._model, self._data
        if np.shape(action) != env.action_space.shape:
            raise ValueError("Action dimension mismatch")
        action = np.clip(action, env.action_space.low, env.action_space.high)
        self._set_action(action)
        mujoco.mj_step(model, data, nstep=env.n_substeps)
        if self._blocked_fingers:
            data.qpos[self._blocked_fingers] = 0.0
            mujoco.mj_forward(model, data)
        observation = self._observation()
        info = {"is_success": env._is_success(observation["achieved_goal"], env.goal)}
        reward = env.compute_reward(observation["achieved_goal"], env.goal, info)
        return observation, reward, False, False, info

    # --- the env's methods, with indices looked up once --------------------------------
    def _set_action(self, action: np.ndarray) -> None:
        """fetch_env's _set_action, ctrl_set_action and mocap_set_action. The position delta is
        scaled in the action's float32 and the gripper's is zero when blocked, as there; the
        sums are float64 (there the action is concatenated with a float64 list first)."""
        data = self._data
        position = action[:3] * _POSITION_SCALE
        gripper = np.float32(0.0) if self.env.block_gripper else action[3]
        for i, qpos_address in enumerate(self._actuator_qpos):
            data.ctrl[i] = gripper if qpos_address is None else data.qpos[qpos_address] + np.float64(gripper)
        for mocap, body in self._welds:
            data.mocap_pos[mocap] = data.xpos[body]
            data.mocap_quat[mocap] = data.xquat[body]
        data.mocap_pos[0] = data.mocap_pos[0] + position.astype(np.float64)
        data.mocap_quat[0] = data.mocap_quat[0] + _ROTATION_DELTA

    def _velocity(self, site: int, jacobian: np.ndarray, rotational: bool = False) -> np.ndarray:
        """get_site_xvelp (or xvelr) times dt: the site's Jacobian times qvel."""
        if rotational:
            mujoco.mj_jacSite(self._model, self._data, None, jacobian, site)
        else:
            mujoco.mj_jacSite(self._model, self._data, jacobian, None, site)
        return (jacobian @ self._data.qvel) * self._dt

    def _observation(self) -> dict:
        """BaseFetchEnv._get_obs over MujocoFetchEnv.generate_mujoco_observations."""
        data = self._data
        grip_pos = data.site_xpos[self._grip]
        grip_velp = self._velocity(self._grip, self._jacp)
        gripper_state = data.qpos[self._finger_qpos]
        gripper_vel = data.qvel[self._finger_qvel] * self._dt
        if self._object is None:
            achieved_goal = grip_pos.copy()
            parts = [grip_pos, gripper_state, grip_velp, gripper_vel]
        else:
            object_pos = data.site_xpos[self._object]
            object_rot = rotations.mat2euler(data.site_xmat[self._object].reshape(3, 3))
            object_velp = self._velocity(self._object, self._jacp) - grip_velp
            object_velr = self._velocity(self._object, self._jacr, rotational=True)
            achieved_goal = object_pos.copy()
            parts = [grip_pos, object_pos, object_pos - grip_pos, gripper_state, object_rot, object_velp,
                     object_velr, grip_velp, gripper_vel]
        return {"observation": np.concatenate(parts), "achieved_goal": achieved_goal,
                "desired_goal": self.env.goal.copy()}


def lean_or_own_step(env: MujocoFetchEnv):
    """The lean step of `env` where the installed gymnasium-robotics is the verified one, else `env`."""
    return LeanFetchEnv(env) if lean_step_verified() else env
