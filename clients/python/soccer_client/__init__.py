"""Python client of the soccer.v1 robot soccer server.

- `SoccerClient`: one method per RPC; refused calls raise `SoccerError` (status and message).
- `SoccerParallelEnv`: PettingZoo ParallelEnv, one agent per robot of the team it drives.
- `SoccerGymEnv`: Gymnasium multi-agent env for EPyMARL's gymma wrapper, registered as
  `soccer_client/Soccer-v1` (from outside: `gymnasium.make("soccer_client:soccer_client/Soccer-v1")`,
  which imports this package first).
- `python -m soccer_client.opponent`: a scripted Python team that joins a match.
"""

from soccer_client.client import MatchInfo, SoccerClient, SoccerError

__all__ = ["MatchInfo", "SoccerClient", "SoccerError", "SoccerParallelEnv", "SoccerGymEnv"]

ENV_ID = "soccer_client/Soccer-v1"


def __getattr__(name):
    # the environments pull in gymnasium and pettingzoo only when asked for
    if name == "SoccerParallelEnv":
        from soccer_client.pettingzoo_env import SoccerParallelEnv

        return SoccerParallelEnv
    if name == "SoccerGymEnv":
        from soccer_client.gym_env import SoccerGymEnv

        return SoccerGymEnv
    raise AttributeError(name)


def _register() -> None:
    try:
        import gymnasium
    except ImportError:  # gymnasium is a dependency; a broken install only loses the id
        return
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="soccer_client.gym_env:SoccerGymEnv")


_register()
