"""Stable-Baselines3 PPO and sb3-contrib MaskablePPO, the real packages, training on
pherl's scenarios through pherl.sb3.SB3VecEnv: what the stand-in base class of
python/tests/test_sb3.py cannot show (SB3's own rollout buffer, terminal-observation
bootstrapping, sb3-contrib's masking checks, torch). Small budgets: a few seconds each."""

from __future__ import annotations

import numpy as np
import torch
from sb3_contrib import MaskablePPO
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from pherl.sb3 import SB3VecEnv
from pherl_cases import SCENARIOS

N_STEPS = 32  # per sub-env per rollout; configs/highway.yaml has 100 slots (sub-envs)
POLICY = {"net_arch": [32, 32]}


class Dones(BaseCallback):
    """Counts the sub-env episodes that end in SB3's rollouts, and checks that each one
    hands SB3 a terminal observation of the observation space's shape."""

    def __init__(self):
        super().__init__()
        self.dones = 0

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done:
                self.dones += 1
                t = info["terminal_observation"]
                assert t.shape == self.training_env.observation_space.shape
        return True


class CheckedVecEnv(SB3VecEnv):
    """SB3VecEnv that checks every action it is given against the mask it showed for
    that step: counts the active slots' illegal actions and the masked-out entries."""

    def reset(self):
        self.illegal = getattr(self, "illegal", 0)
        self.masked_out = getattr(self, "masked_out", 0)
        return super().reset()

    def step_async(self, actions):
        mask = self.action_masks()
        a = np.asarray(actions).reshape(self.num_envs)
        active = self._infos["active"].astype(bool)
        legal = mask[np.arange(self.num_envs), a]
        self.illegal += int((active & ~legal).sum())
        self.masked_out += int((~mask[active]).sum())
        super().step_async(actions)


def _params(model):
    return torch.cat([p.detach().flatten().clone() for p in model.policy.parameters()])


def test_ppo_learns_on_highway_yaml_and_predicts_actions_of_its_space():
    env = SB3VecEnv(str(SCENARIOS["highway"]), copies=1, seed=0)
    n = env.num_envs
    model = PPO("MlpPolicy", env, n_steps=N_STEPS, batch_size=N_STEPS * n // 4, n_epochs=2,
                policy_kwargs=POLICY, seed=0, device="cpu")
    before = _params(model)
    cb = Dones()
    model.learn(total_timesteps=3 * N_STEPS * n, callback=cb)
    assert model.num_timesteps == 3 * N_STEPS * n
    assert cb.dones > 0, "no vehicle arrived: SB3's terminal-observation path did not run"
    after = _params(model)
    assert torch.isfinite(after).all() and not torch.equal(before, after)

    obs = env.reset()
    for _ in range(50):
        actions, _ = model.predict(obs, deterministic=True)
        assert actions.shape == (n,) and np.issubdtype(actions.dtype, np.integer)
        assert ((0 <= actions) & (actions < env.action_space.n)).all()
        obs, rew, dones, infos = env.step(actions)
        assert obs.shape == (n,) + env.observation_space.shape and np.isfinite(rew).all()
    env.close()


def test_maskable_ppo_never_takes_a_masked_action():
    env = CheckedVecEnv(str(SCENARIOS["highway"]), copies=1, seed=1)
    n = env.num_envs
    model = MaskablePPO("MlpPolicy", env, n_steps=N_STEPS, batch_size=N_STEPS * n // 4,
                        n_epochs=2, policy_kwargs=POLICY, seed=0, device="cpu")
    model.learn(total_timesteps=2 * N_STEPS * n)
    assert model.num_timesteps == 2 * N_STEPS * n
    assert env.masked_out > 0, "no action was ever masked: the check below would be vacuous"
    assert env.illegal == 0, f"{env.illegal} masked actions taken in training"
    assert torch.isfinite(_params(model)).all()

    # Evaluation rollout: with the env's masks, never a masked action; the same policy
    # asked without masks picks masked actions (so the masks are what keeps it legal).
    env.illegal = env.masked_out = 0
    unmasked_illegal = 0
    obs = env.reset()
    for _ in range(150):
        mask = env.action_masks()
        active = env._infos["active"].astype(bool)
        free, _ = model.predict(obs, deterministic=False)
        unmasked_illegal += int((active & ~mask[np.arange(n), free]).sum())
        actions, _ = model.predict(obs, action_masks=mask, deterministic=False)
        obs, rew, dones, infos = env.step(actions)
    assert env.masked_out > 0 and env.illegal == 0, env.illegal
    assert unmasked_illegal > 0
    env.close()
