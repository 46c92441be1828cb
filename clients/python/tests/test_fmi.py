"""The FMUs (docs/fmi.md) through FMPy and FMUGym from PyPI, unmodified: FMPy's validation
finds no problem; simulate_fmu plays a 10-minute game whose recorded outputs equal the
in-process world's (`fmu reference`, SoccerEnv::step) value for value; FMU states get, set,
serialize and deserialize, and a tampered one is refused; two instances are independent;
FMUGym steps an agent on the bouncing ball."""

import subprocess

import numpy as np
import pytest
from conftest import binary
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from fmugym import FMUGym, FMUGymConfig, VarSpace

HALF_FRAMES = 6000  # the default: two 5-minute halves


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmu")
    subprocess.run([str(binary("fmu")), "bundle", "--out-dir", str(out)], check=True)
    return {"soccer": str(out / "soccer.fmu"), "ball": str(out / "bouncing_ball.fmu")}


def actions(k):
    return [(k * 7 + j * 3 + k // 11) % 20 for j in range(5)]


def test_fmpy_validation_reports_no_problem(fmus):
    for path in fmus.values():
        assert validate_fmu(path) == [], path
    md = read_model_description(fmus["soccer"])
    assert md.fmiVersion == "3.0"
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    obs = next(v for v in md.modelVariables if v.name == "home_obs")
    assert [d.start for d in obs.dimensions] == [5, 46]


def test_a_ten_minute_game_through_simulate_fmu_equals_the_in_process_world(fmus, tmp_path):
    # 2 x 6000 frames at 2 frames a decision, and room for the restarts between: the FMU
    # ends the simulation at the game's end
    seed, n = 3, HALF_FRAMES + 600
    # the input signal: one action row a decision. FMPy 0.3's Input cannot feed array
    # inputs (its findEvents and apply index them as scalars), so the signal goes in through
    # simulate_fmu's step_finished callback, FMPy's documented hook for interacting
    sig = [actions(k) for k in range(n)]
    (tmp_path / "actions.txt").write_text("\n".join(" ".join(map(str, a)) for a in sig) + "\n")
    step = {"k": 0}

    def step_finished(time, recorder):
        step["k"] += 1
        if step["k"] < n:
            md = recorder.modelDescription
            vr = next(v.valueReference for v in md.modelVariables if v.name == "home_actions")
            recorder.fmu.setInt32([vr], sig[step["k"]])
        return True

    names = ["home_obs", "away_obs", "home_state", "away_state", "ball", "robots",
             "home_robot_rewards", "away_robot_rewards", "home_team_reward", "away_team_reward",
             "home_total_reward", "away_total_reward", "frame", "half", "score",
             "home_reset_reason", "away_reset_reason", "terminated"]
    r = simulate_fmu(fmus["soccer"], start_values={"seed": seed, "home_actions": sig[0]},
                     stop_time=n * 0.1, output_interval=0.1, output=names,
                     step_finished=step_finished)
    floats, ints = tmp_path / "ref.f32", tmp_path / "ref.i32"
    subprocess.run([str(binary("fmu")), "reference", "--seed", str(seed), "--actions",
                    str(tmp_path / "actions.txt"), "--floats", str(floats), "--ints", str(ints)],
                   check=True)
    ref_i = np.fromfile(ints, dtype="<i4").reshape(-1, 7)
    rows = len(ref_i)
    ref_f = np.fromfile(floats, dtype="<f4").reshape(rows, -1)
    assert len(r) == rows, f"{len(r)} recorded rows, the reference played {rows - 1} decisions"
    assert ref_i[-1, 6] == 1 and bool(r["terminated"][-1]), "the game ended in both"
    got_f = np.concatenate([np.asarray(r[nm], dtype=np.float32).reshape(rows, -1)
                            for nm in names[:12]], axis=1)
    assert got_f.shape == ref_f.shape
    # value for value: the same bits
    assert np.array_equal(got_f.view(np.uint32), ref_f.view(np.uint32))
    got_i = np.concatenate([np.asarray(r[nm]).reshape(rows, -1).astype(np.int32)
                            for nm in names[12:]], axis=1)
    assert np.array_equal(got_i, ref_i)
    assert ref_i[-1, 2] + ref_i[-1, 3] > 0, "goals were scored in ten minutes"


def _slave(path, name="a", unzipdir=None):
    md = read_model_description(path)
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir or extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vrs


def test_fmu_state_get_set_serialize_round_trips_and_refuses_tampering(fmus):
    fmu, vr = _slave(fmus["soccer"])
    fmu.setUInt64([vr["seed"]], [11])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    t = 0.0
    for k in range(10):
        fmu.setInt32([vr["home_actions"]], actions(k))
        fmu.doStep(t, 0.1)
        t += 0.1
    state = fmu.getFMUState()
    blob = fmu.serializeFMUState(state)

    def play():
        nonlocal t
        out = []
        for k in range(10, 20):
            fmu.setInt32([vr["home_actions"]], actions(k))
            fmu.doStep(t, 0.1)
            t += 0.1
            out.append(np.array(fmu.getFloat32([vr["home_obs"]], nValues=230)))
        return np.stack(out)

    first = play()
    t = 1.0
    fmu.setFMUState(state)
    assert np.array_equal(play(), first)
    t = 1.0
    restored = fmu.deserializeFMUState(blob)
    fmu.setFMUState(restored)
    assert np.array_equal(play(), first)
    bad = bytearray(blob)
    bad[len(bad) // 2] ^= 1
    with pytest.raises(FMICallException):
        fmu.deserializeFMUState(bytes(bad))
    fmu.freeFMUState(state)
    fmu.freeFMUState(restored)
    # bad input: an error status (logged with the variable and value), never a crash
    with pytest.raises(FMICallException):
        fmu.setInt32([vr["home_actions"]], [0, 1, 2, 99, 0])
    with pytest.raises(FMICallException):
        fmu.doStep(t, 0.05)
    fmu.terminate()
    fmu.freeInstance()


def test_two_instances_in_one_process_are_independent(fmus):
    # one library loaded once, two instances of it
    unzipdir = extract(fmus["soccer"])
    a, vr = _slave(fmus["soccer"], "a", unzipdir)
    b, _ = _slave(fmus["soccer"], "b", unzipdir)
    for fmu, seed in ((a, 1), (b, 2)):
        fmu.setUInt64([vr["seed"]], [seed])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    for k in range(5):
        a.doStep(k * 0.1, 0.1)
        b.doStep(k * 0.1, 0.1)
    oa = a.getFloat32([vr["ball"]], nValues=6)
    ob = b.getFloat32([vr["ball"]], nValues=6)
    assert list(oa) != list(ob)
    for f in (a, b):
        f.terminate()
        f.freeInstance()


def test_the_ball_through_simulate_fmu_with_an_input_signal(fmus):
    sig = np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 15.0), (3.0, 15.0)],
                   dtype=[("time", np.float64), ("thrust", np.float64)])
    r = simulate_fmu(fmus["ball"], stop_time=3.0, output_interval=0.01, input=sig)
    assert r["bounces"][-1] >= 1
    assert r["h"][-1] > 1.0, "the thrust lifts the ball after t = 1"


def test_fmugym_steps_an_agent_on_the_ball(fmus):
    class Ball(FMUGym):
        def compute_reward(self, *args, **kwargs):
            return 0.0

        def _process_reward(self, obs, acts, info):
            return -abs(float(obs[0]) - 0.5)

        def _noisy_init(self):
            # FMUGym's documented hook for randomised starts: none here
            return {}

    inputs = VarSpace("inputs")
    inputs.add_var_box("thrust", -20.0, 20.0)
    outputs = VarSpace("outputs")
    outputs.add_var_box("h", 0.0, 100.0)
    outputs.add_var_box("v", -100.0, 100.0)
    cfg = FMUGymConfig(fmu_path=fmus["ball"], start_time=0.0, stop_time=2.0,
                       sim_step_size=0.01, action_step_size=0.05, inputs=inputs,
                       outputs=outputs, random_vars=VarSpace("random_vars"))
    env = Ball(cfg)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (2,) and abs(obs[0] - 1.0) < 1e-6
    rng = np.random.default_rng(0)
    for _ in range(30):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample()
                                                         if rng.random() < 0.5 else
                                                         np.array([20.0], dtype=np.float32))
        assert np.isfinite(obs).all() and obs[0] >= 0.0
    env.close()
