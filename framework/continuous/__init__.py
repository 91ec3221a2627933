"""Continuous-action baselines (TD3, SAC) behind the same loop as Algorithm 1.

Importing this package registers every agent kind in `framework.registry.AGENTS`, the registry
the root key `agent` (set by each algo preset) picks from:
    template  framework.template.Agent, Algorithm 1 on discrete bin actions (decqn ... dac_ddpg)
    td3       framework.continuous.td3.TD3Agent
    sac       framework.continuous.sac.SACAgent
An agent class says which action space it needs with a class attribute `action_space`
("discrete" when absent); the config check compares it with the root key `action_space`.
"""
from framework import template  # noqa: F401  (registers "template")
from framework.continuous import sac, td3  # noqa: F401  (register td3 and sac)


def needed_action_space(agent_class) -> str:
    """The action space an agent class acts in: "discrete" or "continuous"."""
    return getattr(agent_class, "action_space", "discrete")
