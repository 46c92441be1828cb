"""The thin client against a real server: every RPC, and refusals as exceptions."""

import grpc
import pytest

from soccer_client import SoccerClient, SoccerError


def test_spec_describes_the_layouts(server):
    with SoccerClient(server) as c:
        s = c.spec()
    assert s.protocol == "soccer.v1"
    assert s.robots_per_team == 5 and list(s.slot_names) == ["GK", "D1", "D2", "F1", "F2"]
    assert len(s.observation) == s.obs_dim == 46
    assert len(s.state) == s.state_dim == 76
    assert len(s.actions) == 20 and s.actions[19].name == "stop"


def test_a_match_round_trip(server):
    with SoccerClient(server) as c:
        m = c.create_match(seed=4, worlds=2, away="scripted", half_frames=100)
        assert m.home_token and not m.away_token
        first = c.reset(m.match_id, m.owner_token)
        assert len(first.worlds) == 2 and len(first.worlds[0].obs) == 5 * 46
        snap = c.snapshot(m.match_id, m.owner_token)
        a = c.step(m.match_id, m.home_token, [[0] * 5, [1] * 5])
        assert a.worlds[0].frame == 2 and len(a.worlds[0].robot_reward) == 5
        c.restore(m.match_id, m.owner_token, snap)
        b = c.step(m.match_id, m.home_token, [[0] * 5, [1] * 5])
        assert list(b.worlds[1].obs) == list(a.worlds[1].obs), "restore replays bit for bit"
        assert list(c.observe(m.match_id, m.home_token).worlds[0].obs) == list(b.worlds[0].obs)
        c.close_match(m.match_id, m.owner_token)
        with pytest.raises(SoccerError) as e:
            c.observe(m.match_id, m.home_token)
        assert e.value.code == grpc.StatusCode.NOT_FOUND


def test_bad_calls_raise_with_the_servers_status_and_message(server):
    with SoccerClient(server) as c:
        m = c.create_match(seed=1)
        with pytest.raises(SoccerError) as e:
            c.step(m.match_id, m.home_token, [[0] * 5])
        assert e.value.code == grpc.StatusCode.FAILED_PRECONDITION
        assert "Reset" in e.value.message
        # a team's token resets, snapshots and closes nothing: the owner token does
        for call in (c.reset, c.snapshot, c.close_match):
            with pytest.raises(SoccerError) as e:
                call(m.match_id, m.home_token)
            assert e.value.code == grpc.StatusCode.PERMISSION_DENIED
            assert "owner token" in e.value.message
        c.reset(m.match_id, m.owner_token)
        with pytest.raises(SoccerError) as e:
            c.step(m.match_id, m.home_token, [[0, 0, 0, 0, 99]])
        assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT
        assert "99" in e.value.message and e.value.method == "Step"
        with pytest.raises(SoccerError) as e:
            c.step(m.match_id, "not-a-token", [[0] * 5])
        assert e.value.code == grpc.StatusCode.PERMISSION_DENIED
        with pytest.raises(SoccerError) as e:
            c.create_match(worlds=100000)
        assert e.value.code == grpc.StatusCode.RESOURCE_EXHAUSTED
        with pytest.raises(ValueError):
            c.create_match(away="nobody")
        # the match is unharmed by the refused calls
        assert c.step(m.match_id, m.home_token, [[0] * 5]).worlds[0].frame == 2


def test_streamed_and_unary_steps_play_the_same_match(server):
    frames = {}
    for stream in (True, False):
        with SoccerClient(server, stream=stream) as c:
            assert c.streams == stream
            m = c.create_match(seed=9, away="scripted", half_frames=100)
            c.reset(m.match_id, m.owner_token)
            seen = [c.step(m.match_id, m.home_token, [[k % 20] * 5]) for k in range(30)]
            frames[stream] = [list(r.worlds[0].obs) + [r.worlds[0].total_reward] for r in seen]
            c.close_match(m.match_id, m.owner_token)
    assert frames[True] == frames[False]


def test_reflection_answers_python_grpcio_reflection(server):
    # grpcio-reflection's client speaks grpc.reflection.v1alpha
    from grpc_reflection.v1alpha.proto_reflection_descriptor_database import (
        ProtoReflectionDescriptorDatabase,
    )

    with grpc.insecure_channel(server) as ch:
        db = ProtoReflectionDescriptorDatabase(ch)
        assert "soccer.v1.Soccer" in list(db.get_services())
        step = db.FindFileContainingSymbol("soccer.v1.Soccer")
        assert step.package == "soccer.v1"


def test_an_altered_snapshot_is_refused(server):
    with SoccerClient(server) as c:
        m = c.create_match(seed=4, away="scripted")
        c.reset(m.match_id, m.owner_token)
        snap = bytearray(c.snapshot(m.match_id, m.owner_token))
        snap[len(snap) // 2] ^= 0x40
        with pytest.raises(SoccerError) as e:
            c.restore(m.match_id, m.owner_token, bytes(snap))
        assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT and "MAC" in str(e.value)


def test_the_installed_package_is_typed_and_its_generated_modules_come_from_the_build():
    from pathlib import Path

    import soccer_client

    pkg = Path(soccer_client.__file__).parent
    assert (pkg / "py.typed").is_file()
    assert (pkg / "v1" / "soccer_pb2.pyi").is_file() and (pkg / "v1" / "soccer_pb2_grpc.py").is_file()
    source = Path(__file__).resolve().parents[1] / "soccer_client"
    assert not (source / "v1").exists(), "the build writes nothing into the source tree"
