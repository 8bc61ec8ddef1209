"""A ``gymnasium.Env`` over :class:`mjdob.env.Env` (extra ``mjdob[gym]``).

Registered as ``mjdob/Scenario-v0``; ``gymnasium.make("mjdob.gym_env:mjdob/Scenario-v0",
scenario="hvac-paper")`` imports this module and makes one (``scenario`` is a registered
name or a :class:`~mjdob.Scenario`; ``overrides`` takes ``--set`` strings such as
``["horizon=600"]``). The observation space is the measurement's (``Box`` of the plant's
outputs, float64), the action space the plant's inputs between its limits; ``info`` is
:meth:`mjdob.env.Env.step`'s, its ``truth`` entry for evaluation only.
"""
from __future__ import annotations

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as err:  # pragma: no cover - the extra is missing
    from .errors import ConfigError
    raise ConfigError("mjdob.gym_env needs gymnasium: pip install 'mjdob[gym]'") from err

from .env import Env

ENV_ID = "mjdob/Scenario-v0"


class GymEnv(gym.Env):
    """One scenario as a gymnasium environment (see the module).

    Parameters
    ----------
    scenario : str or Scenario
        A registered scenario name (``mjdob list``) or a Scenario.
    overrides : list of str, optional
        ``--set`` style overrides applied to it, e.g. ``["horizon=600"]``.
    render_mode : None
        No rendering (``mjdob view`` draws a saved run).
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario="hvac-paper", overrides=(), render_mode=None):
        import mjdob
        sc = mjdob.get_scenario(scenario) if isinstance(scenario, str) else scenario
        if overrides:
            sc = mjdob.apply_overrides(sc, list(overrides))
        self.env = Env(sc)
        self.render_mode = render_mode
        p, m = len(self.env.signals["y"]), len(self.env.signals["u"])
        self.observation_space = spaces.Box(-np.inf, np.inf, (p,), np.float64)
        self.action_space = spaces.Box(self.env.u_low, self.env.u_high, (m,), np.float64)

    def reset(self, *, seed=None, options=None):
        """:meth:`mjdob.env.Env.reset`, the observation as float64."""
        super().reset(seed=seed)
        obs, info = self.env.reset(seed=seed)
        return obs.astype(np.float64), info

    def step(self, action):
        """:meth:`mjdob.env.Env.step` with ``action`` the plant's inputs."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs.astype(np.float64), reward, terminated, truncated, info

    def close(self):
        """Free the plant."""
        self.env.close()


def register() -> None:
    """Register :data:`ENV_ID` (once)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="mjdob.gym_env:GymEnv",
                     disable_env_checker=False)


register()
