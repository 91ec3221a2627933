"""Agents behind the learner loop (registry AGENTS, root key `agent`, set by each algo preset).

Importing this package registers every agent kind:
    template    framework.agents.template.Agent, Algorithm 1 on discrete bin actions (decqn ... dac_ddpg)
    actor_only  framework.agents.actor_only.ActorOnlyAgent, the factorised actor alone (bc)
    td3         framework.agents.td3.TD3Agent
    sac         framework.agents.sac.SACAgent
An agent class says which action space it needs with a class attribute `action_space`
("discrete" when absent); the config check compares it with the root key `action_space`.
"""
from framework.agents import actor_only, sac, td3, template  # noqa: F401  (registration)


def needed_action_space(agent_class) -> str:
    """The action space an agent class acts in: "discrete" or "continuous"."""
    return getattr(agent_class, "action_space", "discrete")
