"""The experiment: config validation, a tiny end-to-end run into DuckDB, its schedule and its determinism."""

import dataclasses
import json
import subprocess
import sys

import duckdb
import numpy as np
import pytest

from biplab.experiment import loop
from biplab.experiment.config import ExperimentConfig
from biplab.record import DuckDBSink, MemorySink
from biplab.rl.core import increments_of
from biplab.sim import body

TINY = dict(strides=(2,), vision=False, seed=3)


@pytest.mark.parametrize("field,value,match", [
    ("epsilon", 1.5, "epsilon must lie in"),
    ("epsilon_decay", -0.1, "epsilon_decay must lie in"),
    ("gamma", 2.0, "gamma must lie in"),
    ("learning_rate", 0.0, "learning_rate must be positive"),
    ("reward_alpha", -1.0, "reward_alpha must be positive"),
    ("bin_width_deg", 0.0, "bin_width_deg must be positive"),
    ("strides", (25, 0), "strides"),
    ("algorithm", "sarsa", "algorithm: unknown 'sarsa'"),
    ("joint_order", ("hip", "elbow", "ankle"), "elbow"),
    ("physics_timestep_s", 0.003, "physics_timestep_s: .*divide the 10 ms control tick"),
    ("physics_timestep_s", 0.005, "physics_timestep_s: .*half the soles' contact time constant"),
    ("physics_timestep_s", 0.0, "physics_timestep_s"),
    ("stop_from_feet", 1, "stop_from_feet must be true or false, got 1"),
    ("step_from_setpoint", "yes", "step_from_setpoint must be true or false, got 'yes'"),
    ("q_init", "high", "unknown q_init 'high'; known: zero, optimistic"),
    ("epsilon_decay_strides", -1, "epsilon_decay_strides must be a non-negative integer"),
    ("epsilon_decay_strides", 2.5, "epsilon_decay_strides must be a non-negative integer"),
    ("epsilon_decay_strides", True, "epsilon_decay_strides must be a non-negative integer"),
    ("epsilon_hold_share", 1.0, "epsilon_hold_share must lie in \\[0, 1\\) .*got 1.0"),
    ("epsilon_hold_share", -0.1, "epsilon_hold_share must lie in \\[0, 1\\) .*got -0.1"),
    ("epsilon_hold_share", True, "epsilon_hold_share must lie in \\[0, 1\\) .*got True"),
    ("epsilon_hold_share", "0.5", "epsilon_hold_share must lie in \\[0, 1\\) .*got '0.5'"),
    ("joint_action_deg", {"toe": 2.0}, "joint_action_deg: unknown joint\\(s\\) toe; known: hip, knee, ankle"),
    ("joint_action_deg", {"ankle": 3.0}, "joint_action_deg.ankle must be a whole number of .* \\(2 deg\\), got 3"),
    ("joint_action_deg", {"ankle": 0.0}, "joint_action_deg.ankle must be positive, got 0"),
    ("joint_action_deg", [4.0], "joint_action_deg must be a table of joint -> degrees"),
    ("increments_per_side", 0, "increments_per_side must be at least 1, got 0"),  # not a ZeroDivisionError
    ("variant", "10dof", "variant: the experiment's agents own the swing of the ZMP pattern generator's steps, which "
                         "the 10-DOF body cannot walk"),
])
def test_config_validation_names_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        ExperimentConfig(**{field: value})


def test_a_session_steps_its_physics_at_the_configured_timestep():
    # 10 ms control ticks: 5 physics steps of 2 ms (the experiment's default) or 10 of 1 ms (biped.xml's own).
    for timestep, n_steps in ((0.002, 5), (0.001, 10)):
        config = ExperimentConfig(**TINY, physics_timestep_s=timestep)
        session = loop.Session(config, 0, np.random.SeedSequence(0), "t", MemorySink())
        assert session.physics.model.opt.timestep == timestep
        t0 = session.physics.data.time
        session.env.step(session.physics.joint_angle_array())
        assert session.physics.data.time - t0 == pytest.approx(n_steps * timestep)


def test_a_recorded_config_without_a_timestep_is_the_1_ms_it_ran_at():
    assert ExperimentConfig().physics_timestep_s == 0.002
    assert ExperimentConfig.from_recorded({"seed": 4}).physics_timestep_s == 0.001
    assert ExperimentConfig.from_recorded(ExperimentConfig().to_dict()).physics_timestep_s == 0.002


def test_every_session_ends_its_learning_at_the_epsilon_of_a_25_stride_session():
    # Without a hold, epsilon_decay = 0.99 is per episode of a 25-stride session: 0.9 * 0.99 ** 25 = 0.70 after its
    # 25 episodes. A 100-stride session decays by 0.99 ** (25 / 100) = 0.997490 per episode, which after 100
    # episodes is the same 0.9 * 0.99 ** 25; a 50-stride one by 0.99 ** 0.5 = 0.994987.
    config = ExperimentConfig(epsilon_decay=0.99, epsilon_hold_share=0.0)
    assert config.epsilon_decay_for(25) == 0.99
    assert config.epsilon_decay_for(100) == pytest.approx(0.997490, abs=1e-6)
    assert config.epsilon_decay_for(50) == pytest.approx(0.994987, abs=1e-6)
    for n in (25, 50, 75, 100):
        assert 0.9 * config.epsilon_decay_for(n) ** n == pytest.approx(0.9 * 0.99**25)  # 0.7001
    assert dataclasses.replace(config, epsilon_decay_strides=0).epsilon_decay_for(100) == 0.99  # per episode
    # The default holds 0.9 for floor(0.75 n) episodes, 18, 37, 56 and 75, then decays 0.93 ** (25 / (n - hold)):
    # 0.93 ** (25 / 7) = 0.771683 for 25 strides, 0.93 ** (25 / 25) = 0.93 for 100; each ends at
    # 0.9 * 0.93 ** 25 = 0.146662.
    default = ExperimentConfig()
    assert [default.epsilon_hold_for(n) for n in (25, 50, 75, 100)] == [18, 37, 56, 75]
    assert default.epsilon_decay_for(25) == pytest.approx(0.771683, abs=1e-6)
    assert default.epsilon_decay_for(100) == pytest.approx(0.93, abs=1e-12)
    for n in (25, 50, 75, 100):
        end = 0.9 * default.epsilon_decay_for(n) ** (n - default.epsilon_hold_for(n))
        assert end == pytest.approx(0.146662, abs=1e-6)
    # paper_threshold's threshold is the constant epsilon * epsilon_decay (0.837), whatever the session's length
    assert ExperimentConfig(algorithm="paper_threshold").epsilon_decay_for(100) == 0.93
    recorded = ExperimentConfig.from_recorded({"seed": 4})  # a run from before either field
    assert (recorded.epsilon_decay_strides, recorded.epsilon_hold_share) == (0, 0.0)
    # The session hands its own length to its agents.
    session = loop.Session(ExperimentConfig(strides=(100,), vision=False), 0, np.random.SeedSequence(0), "t",
                           MemorySink())
    given = [(a.config.epsilon_decay, a.config.epsilon_hold_episodes) for a in session.agents.values()]
    assert len(given) == 6 and given == [(pytest.approx(0.93, abs=1e-12), 75)] * 6


def test_a_held_session_decays_over_the_episodes_after_its_hold_to_the_same_end():
    # epsilon_hold_share 0.7 with epsilon_decay 0.95: a 25-stride session holds floor(17.5) = 17 episodes at 0.9 and
    # decays over the other 8 by 0.95 ** (25 / 8) = 0.851895 an episode; a 100-stride one holds 70 and decays by
    # 0.95 ** (25 / 30) = 0.958156. Both end at 0.9 * 0.95 ** 25 = 0.249651.
    config = ExperimentConfig(epsilon_hold_share=0.7, epsilon_decay=0.95)
    assert [config.epsilon_hold_for(n) for n in (25, 50, 75, 100)] == [17, 35, 52, 70]
    assert config.epsilon_decay_for(25) == pytest.approx(0.851895, abs=1e-6)
    assert config.epsilon_decay_for(100) == pytest.approx(0.958156, abs=1e-6)
    for n in (25, 50, 75, 100):
        hold, decay = config.epsilon_hold_for(n), config.epsilon_decay_for(n)
        assert 0.9 * decay ** (n - hold) == pytest.approx(0.249651, abs=1e-6)
    agent = config.agent_config("left", "knee", 0.01, 25)
    assert (agent.epsilon_hold_episodes, agent.epsilon_decay) == (17, pytest.approx(0.851895, abs=1e-6))
    # no session length (the agents' own check) and paper_threshold's constant threshold: no hold
    assert config.epsilon_hold_for(None) == 0
    assert ExperimentConfig(algorithm="paper_threshold", epsilon_hold_share=0.7).epsilon_hold_for(25) == 0
    assert ExperimentConfig(epsilon_hold_share=0.0).epsilon_hold_for(100) == 0


def test_a_joint_action_table_keeps_the_2_degree_spacing_for_that_joint_alone():
    # action_deg 6 with 3 increments a side: 2-degree spacing, -6 .. 6 for every joint by default. joint_action_deg
    # {ankle = 4} keeps the spacing for the ankle: 4 / 2 = 2 increments a side, -4, -2, 2, 4; {hip = 8}: 4 a side.
    def increments(config, joint):
        return increments_of(config.agent_config("left", joint, 0.01)).tolist()

    assert {j: increments(ExperimentConfig(), j) for j in ("hip", "knee", "ankle")} == {
        j: [-6, -4, -2, 2, 4, 6] for j in ("hip", "knee", "ankle")}
    config = ExperimentConfig(joint_action_deg={"ankle": 4.0})
    assert {j: increments(config, j) for j in ("hip", "knee", "ankle")} == {
        "hip": [-6, -4, -2, 2, 4, 6], "knee": [-6, -4, -2, 2, 4, 6], "ankle": [-4, -2, 2, 4]}
    assert increments(ExperimentConfig(joint_action_deg={"hip": 8}), "hip") == [-8, -6, -4, -2, 2, 4, 6, 8]
    assert ExperimentConfig.from_recorded(config.to_dict()).joint_action_deg == {"ankle": 4.0}
    # Still hashable, its table by its items (a frozen config was a valid dict key before the table).
    assert hash(config) == hash(ExperimentConfig(joint_action_deg={"ankle": 4})) != hash(ExperimentConfig())
    assert {config: 1}[ExperimentConfig(joint_action_deg={"ankle": 4.0})] == 1
    with pytest.raises(TypeError, match="the config is frozen"):
        config.joint_action_deg["ankle"] = 3.0  # past the whole-bin check, and the hash would change
    import copy
    import pickle

    assert pickle.loads(pickle.dumps(config)) == copy.deepcopy(config) == config  # the workers get it pickled
    assert json.loads(json.dumps(config.to_dict()))["joint_action_deg"] == {"ankle": 4.0}
    assert ExperimentConfig.from_recorded({"seed": 4}).joint_action_deg == {}  # runs before the field: 6 everywhere
    # The session's agents get them.
    session = loop.Session(dataclasses.replace(config, strides=(1,), vision=False), 0, np.random.SeedSequence(0),
                           "t", MemorySink())
    assert {name: agent.increments.max() for name, agent in session.agents.items()} == {
        (leg, j): 4.0 if j == "ankle" else 6.0 for leg in ("left", "right") for j in ("hip", "knee", "ankle")}


def test_a_recorded_config_from_before_the_backed_up_lookup_and_steering_resumes_as_it_ran():
    old = ExperimentConfig.from_recorded({"seed": 4})
    assert (old.lookup_values, old.goal_value, old.obstacle_clearance_m) == ("q", "absorbing", 0.0)
    now = ExperimentConfig.from_recorded(ExperimentConfig().to_dict())
    assert (now.lookup_values, now.goal_value, now.obstacle_clearance_m) == ("backup", "held", 0.45)
    assert (old.target_clearance_m, now.target_clearance_m) == (0.0, 0.30)
    assert (old.vision_relabel, now.vision_relabel) == (False, True)
    assert (old.vision_keep_clearer, now.vision_keep_clearer) == (False, True)
    assert (old.stop_from_feet, now.stop_from_feet) == (False, True)
    assert not old.step_from_setpoint and not now.step_from_setpoint and old.q_init == now.q_init == "zero"
    assert ExperimentConfig(q_init="optimistic").agent_config("left", "hip", 0.01).q_init == "optimistic"
    assert loop.walker_config(0.45, 0.3).stop_from_feet is False
    assert loop.walker_config(0.45, 0.3, True).stop_from_feet is True
    assert loop.walker_config(0.45, 0.0).goal_clearance_m is None
    assert loop.walker_config(0.45, 0.3).goal_clearance_m == 0.3
    assert loop.walker_config(0.0).clearance_m is None and loop.walker_config(0.45).clearance_m == 0.45
    with pytest.raises(ValueError, match="obstacle_clearance_m must be 0 \\(off\\) or positive, got -0.1"):
        ExperimentConfig(obstacle_clearance_m=-0.1)


def test_a_sessions_vision_takes_its_rules_from_the_config():
    now = loop.Session(ExperimentConfig(strides=(1,)), 0, np.random.SeedSequence(0), "t", MemorySink())
    assert (now.goal_fn.relabel, now.goal_fn.keep_clearer, now.goal_fn.on_plan) == (True, True, True)
    old = loop.Session(ExperimentConfig.from_recorded({"strides": [1]}), 0, np.random.SeedSequence(0), "t",
                       MemorySink())
    assert (old.goal_fn.relabel, old.goal_fn.keep_clearer) == (False, False)
    assert loop.Session(ExperimentConfig(strides=(1,), vision=False), 0, np.random.SeedSequence(0), "t",
                        MemorySink()).goal_fn is None


def test_config_from_toml(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text('strides = [3, 4]\nalgorithm = "q_learning"\nepsilon = 0.5\n')
    cfg = ExperimentConfig.from_toml(good, seed=9)
    assert cfg.strides == (3, 4) and cfg.algorithm == "q_learning" and cfg.epsilon == 0.5 and cfg.seed == 9
    (tmp_path / "bad.toml").write_text("strides = [3, \n")
    with pytest.raises(ValueError, match="not valid TOML"):
        ExperimentConfig.from_toml(tmp_path / "bad.toml")
    (tmp_path / "unknown.toml").write_text("epsilonn = 0.5\n")
    with pytest.raises(ValueError, match="unknown key.*epsilonn"):
        ExperimentConfig.from_toml(tmp_path / "unknown.toml")
    with pytest.raises(ValueError, match="cannot be read"):
        ExperimentConfig.from_toml(tmp_path / "missing.toml")


def test_cli_rejects_bad_config_before_writing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("gamma = 3.0\n")
    out = subprocess.run([sys.executable, "-m", "biplab.record", "--config", str(bad), "--out", str(tmp_path)],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "gamma" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "biplab.duckdb").exists()
    out = subprocess.run([sys.executable, "-m", "biplab.record", "--strides", "0"], capture_output=True, text=True)
    assert out.returncode == 2


def _tables(sink_path, run_id):
    con = duckdb.connect(str(sink_path), read_only=True)
    try:
        get = lambda q: con.execute(q, [run_id]).fetchdf()  # noqa: E731
        return {
            "episodes": get("SELECT * EXCLUDE (run_id, duration_s) FROM episodes WHERE run_id = ? "
                            "ORDER BY phase, stride, leg, joint"),
            "steps": get("SELECT * EXCLUDE (run_id) FROM steps WHERE run_id = ? ORDER BY step, leg, joint"),
            "lookup": get("SELECT * EXCLUDE (run_id) FROM lookup WHERE run_id = ? ORDER BY leg, joint, state"),
            "gait": get("SELECT * EXCLUDE (run_id) FROM gait WHERE run_id = ? ORDER BY phase, stride"),
        }
    finally:
        con.close()


@pytest.fixture(scope="module")
def tiny_db(tmp_path_factory):
    path = tmp_path_factory.mktemp("exp") / "biplab.duckdb"
    with DuckDBSink(path) as sink:
        loop.run(ExperimentConfig(**TINY), sink, "run-a")
        loop.run(ExperimentConfig(**TINY), sink, "run-b")
    return path


def test_tiny_experiment_rows_add_up(tiny_db):
    t = _tables(tiny_db, "run-a")
    ep, steps = t["episodes"], t["steps"]
    # Six agents, one episode each per stride and phase: 2 strides x 2 phases x 6.
    assert len(ep) == 24 and set(ep.joint) == {"hip", "knee", "ankle"} and set(ep.leg) == {"left", "right"}
    assert len(steps) == ep.iterations.sum()
    per_episode = steps.groupby(["phase", "stride", "leg", "joint"]).size()
    expected = ep.set_index(["phase", "stride", "leg", "joint"]).iterations
    expected = expected[expected > 0]
    assert per_episode.sort_index().tolist() == expected.sort_index().tolist()
    assert len(t["gait"]) == 4 and len(t["lookup"]) > 0
    con = duckdb.connect(str(tiny_db), read_only=True)
    status = con.execute("SELECT status FROM runs WHERE run_id = 'run-a'").fetchall()
    con.close()
    assert status == [("complete",)]


def test_schedule_order_hip_then_knee_then_ankle(tiny_db):
    steps = _tables(tiny_db, "run-a")["steps"]
    first = steps.groupby(["phase", "stride", "leg", "joint"]).step.min().unstack("joint")
    first = first.dropna()
    assert len(first) > 0
    assert np.all(first.hip < first.knee) and np.all(first.knee < first.ankle)


def test_same_seed_and_config_give_identical_tables(tiny_db):
    a, b = _tables(tiny_db, "run-a"), _tables(tiny_db, "run-b")
    for name in ("episodes", "steps", "lookup", "gait"):
        assert a[name].equals(b[name]), name


def test_memory_sink_gets_the_same_rows():
    sink = MemorySink()
    summary = loop.run(ExperimentConfig(**TINY), sink, "mem")
    assert {r["joint"] for r in summary} == {"hip", "knee", "ankle"}
    assert len(sink.frame("steps")) == sink.frame("episodes").iterations.sum()


def test_a_stride_that_keeps_falling_stops_the_run_and_keeps_what_was_written(tmp_path, monkeypatch):
    # The weak leg's hip and knee keep 1 % of their servo: the body collapses at once after every reset. Without the
    # stall rule the stride would fall for ever (so did the 10-DOF body on the pattern generator: no stride in
    # 10 minutes); with it, the 4th reset of a limit of 3 raises, naming the stride.
    weak = dict(strides=(2,), vision=False, change="weak_servo", weak_servo_share=0.99, change_stride=1)
    monkeypatch.setattr(loop, "MAX_RESETS_PER_STRIDE", 3)
    session = loop.Session(ExperimentConfig(**weak), 0, np.random.SeedSequence(0), "t", MemorySink())
    with pytest.raises(loop.StrideStalled, match="^session 2: learn stride 1 was reset 4 times"):
        session.run_stride("learn", 1)
    assert session.falls == 4
    # The command: stride 1 walks, stride 2 (the change's) stalls after MAX_RESETS_PER_STRIDE = 20 resets; exit 1,
    # one message, stride 1 kept.
    config = tmp_path / "weak.toml"
    config.write_text('strides = [2]\nvision = false\nchange = "weak_servo"\nweak_servo_share = 0.99\n'
                      'change_stride = 2\n')
    out = subprocess.run([sys.executable, "-m", "biplab.record", "--config", str(config), "--out", str(tmp_path),
                          "--no-rerun", "--jobs", "0", "--run-id", "weak"], capture_output=True, text=True)
    assert out.returncode == 1, out.stderr
    assert "run weak failed (StrideStalled: session 2: learn stride 2 was reset 21 times" in out.stderr
    assert "a resume would walk the same stride again: change the config" in out.stderr
    con = duckdb.connect(str(tmp_path / "biplab.duckdb"), read_only=True)
    assert con.execute("SELECT phase, stride FROM gait").fetchall() == [("learn", 1)]


def _setpoint_misses(steps, episodes, config):
    """Per iteration of every agent episode, where the joint landed against the setpoint chain (the start, then
    each action's increment added: what ``step_from_setpoint`` commands): the share within settle_deg, over the
    iterations whose setpoint the episode's envelope (start and goal with their margins) did not clip."""
    increments = increments_of(config.agent_config("left", "hip", 0.01))
    eps = episodes.set_index(["phase", "stride", "leg", "joint"])
    ranges = body.joint_ranges(variant=config.variant)
    within, counted = 0, 0
    for key, d in steps.sort_values("step").groupby(["phase", "stride", "leg", "joint"]):
        start, goal = eps.loc[key, "start_deg"], eps.loc[key, "goal_deg"]
        back, past = config.explore_margin_deg, config.overshoot_margin_deg
        low, high = (start - back, goal + past) if start <= goal else (goal - past, start + back)
        lo, hi = ranges[f"{key[2]}_{key[3]}_pitch"]
        low, high = max(low, lo), min(high, hi)
        setpoint = start
        for action, angle in zip(d.action, d.angle_deg):
            setpoint += increments[action]
            if not low <= setpoint <= high:
                break  # clipped (by the envelope or the joint's range): the chain is not this episode's any more
            counted += 1
            within += abs(angle - setpoint) <= config.settle_deg + 1e-6
    return within, counted


def test_an_action_stepping_the_setpoint_lands_the_joint_where_its_actions_add_up_to():
    # Each iteration ends with the joint within settle_deg (0.5) of its target. Stepped from that target
    # (step_from_setpoint), k actions land the joint within 0.5 deg of start + their increments' sum.
    sink = MemorySink()
    config = ExperimentConfig(**TINY, step_from_setpoint=True)
    loop.run(config, sink, "setpoint")
    within, counted = _setpoint_misses(sink.frame("steps"), sink.frame("episodes"), config)
    assert counted >= 100 and within >= 0.95 * counted, (within, counted)


def test_stepped_from_the_measured_angle_the_shortfalls_add_up(tiny_db):
    # The default: stepped from the measured angle, each iteration's shortfall adds up: 28.9 -> 23.3, 17.6, 12.0
    # for three -6s, where the setpoint would be 10.9 after them.
    t = _tables(tiny_db, "run-a")
    within, counted = _setpoint_misses(t["steps"], t["episodes"], ExperimentConfig(**TINY))
    assert counted >= 100 and within <= 0.6 * counted, (within, counted)
