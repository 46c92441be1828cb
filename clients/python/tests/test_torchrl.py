"""A third-party MARL library trains on the PettingZoo env: TorchRL's PettingZooWrapper
(checked with `check_env_specs`) and independent Q-learning with shared parameters, built from
TorchRL's own parts (MultiAgentMLP, QValueModule, EGreedyModule, DQNLoss, SoftUpdate), as in
its multi-agent IQL example, for a few thousand steps against the scripted team.

Heavy (torch, torchrl): skipped unless torchrl is installed; `bash scripts/test_marl_libs.sh`
installs them into target/marlenv and runs this file. Why TorchRL: its PettingZoo wrapper
takes a `ParallelEnv` as it is, it checks the specs it derives, and it installs from PyPI
with torch alone (no Ray, no Hydra)."""

import math
import time

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from tensordict.nn import TensorDictModule, TensorDictSequential  # noqa: E402
from torchrl.collectors import Collector  # noqa: E402
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer  # noqa: E402
from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402
from torchrl.modules import EGreedyModule, QValueModule, SafeSequential  # noqa: E402
from torchrl.modules.models.multiagent import MultiAgentMLP  # noqa: E402
from torchrl.objectives import DQNLoss, SoftUpdate, ValueEstimators  # noqa: E402

from soccer_client import SoccerParallelEnv  # noqa: E402

FRAMES = 4000
BATCH = 500


def make_env(server):
    pz = SoccerParallelEnv(server, half_frames=1200, window_decisions=40)
    return PettingZooWrapper(
        pz, group_map={"robots": list(pz.possible_agents)}, categorical_actions=True, seed=0
    )


def test_torchrl_iql_trains_on_the_pettingzoo_env(server):
    torch.manual_seed(0)
    env = make_env(server)
    check_env_specs(env)
    obs_key, act_key = ("robots", "observation"), env.action_key
    net = MultiAgentMLP(
        n_agent_inputs=env.observation_spec[obs_key].shape[-1],
        n_agent_outputs=env.full_action_spec[act_key].space.n,
        n_agents=5,
        centralised=False,
        share_params=True,
        depth=2,
        num_cells=64,
    )
    qnet = SafeSequential(
        TensorDictModule(net, in_keys=[obs_key], out_keys=[("robots", "action_value")]),
        QValueModule(
            action_value_key=("robots", "action_value"),
            out_keys=[act_key, ("robots", "action_value"), ("robots", "chosen_action_value")],
            spec=env.full_action_spec_unbatched,
            action_space=None,
        ),
    )
    explore = TensorDictSequential(
        qnet,
        EGreedyModule(
            eps_init=1.0,
            eps_end=0.1,
            annealing_num_steps=FRAMES,
            action_key=act_key,
            spec=env.full_action_spec_unbatched,
        ),
    )
    collector = Collector(env, explore, frames_per_batch=BATCH, total_frames=FRAMES)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(FRAMES), batch_size=64)
    loss = DQNLoss(qnet, delay_value=True)
    loss.set_keys(
        action_value=("robots", "action_value"),
        action=act_key,
        value=("robots", "chosen_action_value"),
        reward=("robots", "reward"),
        done=("robots", "done"),
        terminated=("robots", "terminated"),
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.99)
    target = SoftUpdate(loss, eps=0.99)
    optim = torch.optim.Adam(loss.parameters(), 5e-4)
    losses, frames, start = [], 0, time.time()
    for batch in collector:
        frames += batch.numel()
        buffer.extend(batch.reshape(-1))
        for _ in range(BATCH // 64):
            v = loss(buffer.sample())["loss"]
            v.backward()
            torch.nn.utils.clip_grad_norm_(loss.parameters(), 10.0)
            optim.step()
            optim.zero_grad()
            target.step()
            losses.append(v.item())
        explore[1].step(frames=batch.numel())
        collector.update_policy_weights_()
        reward = batch.get(("next", "robots", "reward")).mean().item()
        print(f"frames {frames}: loss {losses[-1]:.4f}, mean robot reward {reward:.4f}")
    collector.shutdown()
    env.close()
    secs = time.time() - start
    print(f"{frames} frames in {secs:.1f} s ({frames / secs:.0f} env steps/s), {len(losses)} updates")
    assert frames >= FRAMES and len(losses) == (FRAMES // BATCH) * (BATCH // 64)
    assert all(math.isfinite(x) for x in losses), losses
