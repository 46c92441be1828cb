"""dm_env_rpc.v1 against the real env_server: DeepMind's own compliance suite, unmodified (every
class of `dm_env_rpc.v1.compliance`), a dm_env built with its adaptor passing dm_env's
`EnvironmentTestMixin`, the wire contract of proto/dm_env_rpc/v1/dm_env_rpc.proto checked
against the published package's, and a whole match with one team over dm_env_rpc and the other
over soccer.v1 (docs/dm_env_rpc.md)."""

import grpc
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils as dm_env_test_utils
from dm_env_rpc.v1 import compliance, dm_env_adaptor, dm_env_rpc_pb2, error, tensor_utils
from dm_env_rpc.v1 import connection as dm_connection

ADDR = None


@pytest.fixture(autouse=True, scope="module")
def _server_address(server):
    global ADDR
    ADDR = server
    yield


def _connect():
    channel = grpc.insecure_channel(ADDR)
    grpc.channel_ready_future(channel).result(timeout=10)
    return channel, dm_connection.Connection(channel)


def _pack(settings):
    return {k: tensor_utils.pack_tensor(v) for k, v in settings.items()}


WORLD = {"seed": 7, "half_frames": 400}


class _Connected(absltest.TestCase):
    """One connection a test, on its own world (created here, destroyed after)."""

    world_settings = WORLD
    join_settings = {}

    def setUp(self):
        super().setUp()
        self._channel, self._connection = _connect()
        self._world = self._connection.send(
            dm_env_rpc_pb2.CreateWorldRequest(settings=_pack(self.world_settings))
        ).world_name

    def tearDown(self):
        try:
            super().tearDown()
            self._connection.send(dm_env_rpc_pb2.LeaveWorldRequest())
            self._connection.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=self._world))
        finally:
            self._connection.close()
            self._channel.close()

    @property
    def connection(self):
        return self._connection

    @property
    def world_name(self):
        return self._world


class CreateDestroyWorld(compliance.CreateDestroyWorld):
    @property
    def required_world_settings(self):
        return _pack({"seed": 3})

    @property
    def invalid_world_settings(self):
        # (the suite adds the required settings after these, so none of them is "seed")
        return _pack(
            {
                "frame_skip": 0,
                "half_frames": "long",
                "home": "nobody",
                "rules.kickoff": 1.5,
                "reward.score": float("nan"),
                "no_such_setting": 1,
            }
        )

    @property
    def has_multiple_world_support(self):
        return True

    @property
    def connection(self):
        return self._connection

    def setUp(self):
        super().setUp()
        self._channel, self._connection = _connect()

    def tearDown(self):
        self._connection.close()
        self._channel.close()
        super().tearDown()


class JoinLeaveWorld(_Connected, compliance.JoinLeaveWorld):
    @property
    def invalid_join_settings(self):
        return _pack({"team": "middle", "actions": "telepathy", "no_such_setting": 1})


class _Joined(_Connected):
    def setUp(self):
        super().setUp()
        self._specs = self._connection.send(
            dm_env_rpc_pb2.JoinWorldRequest(
                world_name=self._world, settings=_pack(self.join_settings)
            )
        ).specs

    @property
    def specs(self):
        return self._specs

    def join_world(self):
        return self._connection.send(
            dm_env_rpc_pb2.JoinWorldRequest(
                world_name=self._world, settings=_pack(self.join_settings)
            )
        ).specs


class StepDiscrete(_Joined, compliance.Step):
    """Step with the discrete action form (the default)."""


class StepRaw(_Joined, compliance.Step):
    """Step with raw commands."""

    join_settings = {"actions": "raw"}


class Reset(_Connected, compliance.Reset):
    def join_world(self):
        return self._connection.send(
            dm_env_rpc_pb2.JoinWorldRequest(world_name=self._world)
        ).specs


class ResetWorld(_Connected, compliance.ResetWorld):
    pass


class DmEnvAdaptor(dm_env_test_utils.EnvironmentTestMixin, _Connected):
    """A dm_env over dm_env_rpc: short halves, so that 300 decisions reach the game's end."""

    world_settings = {"seed": 11, "half_frames": 100, "frame_skip": 2}

    def make_object_under_test(self):
        return dm_env_adaptor.join_world(self._connection, self._world, {"team": "home"})

    def make_action_sequence(self):
        rng = np.random.default_rng(0)
        for _ in range(300):
            yield {"action": rng.integers(0, 20, size=5, dtype=np.int32)}


def test_the_game_ends_in_a_terminated_step_then_a_new_one_begins():
    channel, conn = _connect()
    try:
        world = conn.send(
            dm_env_rpc_pb2.CreateWorldRequest(
                settings=_pack({"seed": 5, "half_frames": 60, "frame_skip": 2, "rules.halves": False})
            )
        ).world_name
        env = dm_env_adaptor.join_world(conn, world, {})
        step = env.reset()
        assert step.first()
        kinds = []
        for _ in range(200):
            step = env.step({"action": np.full(5, 1, dtype=np.int32)})
            kinds.append(step.step_type)
            if step.last() and step.discount == 0.0:
                break
        assert step.last() and step.discount == 0.0, "no terminal step in 200 decisions"
        assert step.observation["game_over"]
        assert env.step({}).first(), "after the game's end a step begins the next game"
        assert not env.step({}).observation["game_over"]
        env.close()
    finally:
        channel.close()


def test_refusals_come_in_the_stream_and_it_goes_on():
    channel, conn = _connect()
    try:
        with pytest.raises(error.DmEnvRpcError) as e:
            conn.send(dm_env_rpc_pb2.StepRequest())
        assert "not joined" in str(e.value)
        with pytest.raises(error.DmEnvRpcError) as e:
            conn.send(dm_env_rpc_pb2.CreateWorldRequest(settings=_pack({"seed": 1, "frames": 3})))
        assert "frames" in str(e.value)
        world = conn.send(
            dm_env_rpc_pb2.CreateWorldRequest(settings=_pack({"seed": 1}))
        ).world_name
        conn.send(dm_env_rpc_pb2.JoinWorldRequest(world_name=world))
        with pytest.raises(error.DmEnvRpcError):
            conn.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=world))
        conn.send(dm_env_rpc_pb2.LeaveWorldRequest())
        conn.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=world))
    finally:
        channel.close()


def _repeated(f):
    # newer protobuf has is_repeated, older only label (3: repeated)
    return f.is_repeated if hasattr(f, "is_repeated") else f.label == 3


def _fields(descriptor):
    """Every message's fields (name, number, type, label) and every enum's values."""
    out = {}

    def walk(m, prefix):
        out[prefix + m.name] = sorted(
            (f.name, f.number, f.type, _repeated(f), f.message_type.full_name if f.message_type else "")
            for f in m.fields
        )
        for n in m.nested_types:
            walk(n, prefix + m.name + ".")

    for m in descriptor.message_types_by_name.values():
        walk(m, "")
    for e in descriptor.enum_types_by_name.values():
        out[e.name] = sorted((v.name, v.number) for v in e.values)
    for s in descriptor.services_by_name.values():
        out[s.name] = sorted(
            (x.name, x.input_type.full_name, x.output_type.full_name) for x in s.methods
        )
    return out


def test_the_wire_contract_is_the_published_one(server):
    from google.protobuf import descriptor_pool
    from grpc_reflection.v1alpha.proto_reflection_descriptor_database import (
        ProtoReflectionDescriptorDatabase,
    )

    channel = grpc.insecure_channel(server)
    try:
        db = ProtoReflectionDescriptorDatabase(channel)
        pool = descriptor_pool.DescriptorPool(db)
        ours = pool.FindFileContainingSymbol("dm_env_rpc.v1.Environment")
        assert ours.package == "dm_env_rpc.v1"
        assert _fields(ours) == _fields(dm_env_rpc_pb2.DESCRIPTOR)
    finally:
        channel.close()


def test_a_match_with_one_team_over_each_protocol(server):
    """Home over soccer.v1 (a Play stream), away over dm_env_rpc with its token: one match in
    lockstep to the game's end, both seeing the same score from their sides, neither late."""
    import threading

    from soccer_client import SoccerClient

    with SoccerClient(server) as c:
        m = c.create_match(
            seed=21, home="client", away="client", half_frames=120, deadline_ms=20000
        )
        c.reset(m.match_id, m.owner_token)
        away = {}

        def play_away():
            channel, conn = _connect()
            try:
                env = dm_env_adaptor.join_world(conn, m.match_id, {"token": m.away_token})
                rng = np.random.default_rng(1)
                decisions, step = 0, env.step({})
                assert step.first()
                while not (step.last() and step.discount == 0.0):
                    step = env.step({"action": rng.integers(0, 20, size=5, dtype=np.int32)})
                    if not step.first():
                        decisions += 1
                away["decisions"] = decisions
                away["score"] = list(step.observation["score"])
                away["late"] = int(step.observation["late_decisions"])
                env.close()
            except Exception as e:  # reported by the main thread
                away["error"] = repr(e)
            finally:
                channel.close()

        t = threading.Thread(target=play_away)
        t.start()
        rng = np.random.default_rng(2)
        decisions = 0
        while True:
            r = c.step(m.match_id, m.home_token, [rng.integers(0, 20, size=5).tolist()])
            decisions += 1
            w = r.worlds[0]
            if w.game_over:
                break
        t.join(timeout=120)
        assert "error" not in away, away.get("error")
        assert away["decisions"] == decisions, (away, decisions)
        assert away["score"] == [w.score_theirs, w.score_mine]
        assert away["late"] == 0 and r.late_decisions == 0
        c.close_match(m.match_id, m.owner_token)
