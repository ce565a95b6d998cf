"""Changes of the world (biplab.sim.world_change, biplab.experiment.world): made through the model, checked against
the simulator's ground truth and hand-worked numbers; the change's event row exactly once, in DuckDB and in the
Rerun log; a resumed session makes a change again from its checkpoint; the same seed and config give the same tables.
"""

import math
import subprocess
import sys

import duckdb
import numpy as np
import pytest
from _schema_versions import downgrade
from dm_control import mujoco

from biplab.experiment import loop
from biplab.experiment.config import ExperimentConfig
from biplab.record import DuckDBSink, MemorySink, RunInfo
from biplab.sim import load, walker as walker_mod, world_change as wc

G = 9.81
# One hinge about y at the origin, a point mass m at x = L (horizontal at q = 0), held at q = 0 by a position servo
# named like the biped's left hip (kp 1200, kv 24, torque limit 150 N m, as biplab/sim/biped.xml has it).
ARM = """
<mujoco>
  <option timestep="0.001" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="arm">
      <joint name="left_hip_pitch" type="hinge" axis="0 1 0" damping="50"/>
      <inertial pos="{L} 0 0" mass="{m}" diaginertia="1e-4 1e-4 1e-4"/>
      <geom type="sphere" size="0.02" pos="{L} 0 0" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <position name="left_hip_pitch" joint="left_hip_pitch" kp="1200" kv="24" forcerange="-150 150"/>
  </actuator>
</mujoco>
"""


def _arm(mass, length=1.0):
    return mujoco.Physics.from_xml_string(ARM.format(L=length, m=mass))


def _settle(physics, seconds=6.0):
    physics.data.ctrl[:] = 0.0
    for _ in range(int(seconds / physics.model.opt.timestep)):
        physics.step()
    return float(physics.data.qpos[0])


def _sag(tau, kp):
    """The angle where kp q = tau cos q (the servo against the arm's weight), by fixed-point iteration."""
    q = 0.0
    for _ in range(100):
        q = tau * math.cos(q) / kp
    return q


def test_weak_servo_leaves_the_biped_leg_with_0_6_of_its_kp_and_torque():
    physics = load(variant="12dof").physics
    model = physics.model
    before = {k: np.array(getattr(model, k), copy=True) for k in ("actuator_gainprm", "actuator_biasprm",
                                                                   "actuator_forcerange")}
    baseline = wc.ServoBaseline.of(physics, wc.servo_names("left"))
    wc.weaken_servos(physics, baseline, 0.4)
    for name in ("left_hip_pitch", "left_knee_pitch"):
        i = model.name2id(name, "actuator")
        assert model.actuator_gainprm[i, 0] == pytest.approx(720.0)  # 0.6 x 1200 (biped.xml)
        assert model.actuator_biasprm[i, 1] == pytest.approx(-720.0)
        assert model.actuator_biasprm[i, 2] == pytest.approx(-24.0)  # the damping stays
        assert list(model.actuator_forcerange[i]) == pytest.approx([-90.0, 90.0])  # 0.6 x 150
    changed = {model.name2id(n, "actuator") for n in ("left_hip_pitch", "left_knee_pitch")}
    for key, old in before.items():
        rows = [i for i in range(model.nu) if i not in changed]
        assert np.array_equal(getattr(model, key)[rows], old[rows]), key  # the other servos are untouched
    wc.weaken_servos(physics, baseline, 0.4)  # made again (a resume): the same model, not 0.36x
    assert model.actuator_gainprm[min(changed), 0] == pytest.approx(720.0)


def test_a_weak_servo_sags_tau_over_kp_more_under_a_known_load():
    tau = 3.0 * G * 1.0  # 3 kg at 1 m: 29.43 N m, inside both torque limits
    strong = _settle(_arm(3.0))
    weak_physics = _arm(3.0)
    wc.weaken_servos(weak_physics, wc.ServoBaseline.of(weak_physics, ["left_hip_pitch"]), 0.4)
    weak = _settle(weak_physics)
    assert strong == pytest.approx(_sag(tau, 1200.0), abs=2e-5)  # 0.02452 rad
    assert weak == pytest.approx(_sag(tau, 720.0), abs=2e-5)  # 0.04084 rad
    assert weak - strong == pytest.approx(tau / 720.0 - tau / 1200.0, rel=0.02)  # 0.01635 rad more


def test_a_weak_servo_no_longer_holds_a_load_above_its_weakened_torque():
    mass = 120.0 / G  # 120 N m at 1 m: under the 150 N m limit, over 0.6 x 150 = 90
    strong = _settle(_arm(mass))
    weak_physics = _arm(mass)
    wc.weaken_servos(weak_physics, wc.ServoBaseline.of(weak_physics, ["left_hip_pitch"]), 0.4)
    weak_physics.data.ctrl[:] = 0.0
    for _ in range(300):  # 0.3 s: the arm is falling, the servo pushing at its weakened limit
        weak_physics.step()
    assert strong == pytest.approx(_sag(120.0, 1200.0), abs=1e-4)
    assert float(weak_physics.data.actuator_force[0]) == pytest.approx(-90.0)
    # it sinks until the weight's torque has come down to the servo's limit: 120 cos q = 90 (0.723 rad, not 0.1)
    assert _settle(weak_physics) == pytest.approx(math.acos(90.0 / 120.0), abs=1e-4)


def _walked_steps(scale, ticks=900):
    """The planned forward length of each step of a straight walk (from each plan's footholds), and the swing
    leg's hip pitch excursion in each plan (deg: the reference's range over the step)."""
    env = load(seed=0, variant="12dof")
    env.reset()
    physics = env.physics
    walker = walker_mod.Walker(walker_mod.WalkerConfig(), env.control_timestep())
    walker.reset(physics)
    if scale is not None:
        wc.set_stride_length(walker, walker.config.gait.stride_length_m * scale)
    walker.goal = np.array([20.0, 0.0])
    lengths, hips, plan = [], [], None
    for _ in range(ticks):
        ref = walker(physics)
        if walker.plan is not plan and walker.plan.swing_leg is not None:
            plan = walker.plan
            swing, stance = plan.feet_end[plan.swing_leg], plan.feet_end[plan.stance_leg]
            lengths.append((swing.x - stance.x) * math.cos(swing.yaw) + (swing.y - stance.y) * math.sin(swing.yaw))
            hip = plan.joints_deg[:, walker.pg.joints.index(f"{plan.swing_leg}_hip_pitch")]
            hips.append(float(hip.max() - hip.min()))
        assert not env.step(ref).last()
    return lengths, hips


def test_new_goals_scales_the_planned_step_length_and_moves_the_joint_goals():
    (nominal, hip_n), (longer, hip_l), (shorter, hip_s) = (_walked_steps(s) for s in (None, 1.3, 0.7))
    assert wc.step_length_m(walker_mod.Walker(walker_mod.WalkerConfig(), 0.01)) == pytest.approx(0.15)
    # the walker shortens a step by |turn| / 30 deg while it corrects its heading (a fraction of a degree on this
    # straight walk: under 0.5 mm), so the planned steps lie within 1 mm of the asked-for lengths
    assert nominal[-4:] == pytest.approx([0.15] * 4, abs=1e-3)  # the gait's 0.30 m stride, two steps
    assert longer[-4:] == pytest.approx([0.195] * 4, abs=1e-3)  # 1.3 x 0.15
    assert shorter[-4:] == pytest.approx([0.105] * 4, abs=1e-3)  # 0.7 x 0.15
    for s, n, l in zip(hip_s[-4:], hip_n[-4:], hip_l[-4:]):  # the swing hip's goals move with the step
        assert s + 1.0 < n < l - 1.0


# --- in the experiment -----------------------------------------------------------------------------------------
CONFIG = ExperimentConfig(strides=(4,), seed=3, vision=False, execute=False, change="weak_servo", change_stride=3)


def _sink():
    sink = MemorySink()
    sink.start_run(RunInfo("r", CONFIG.seed, CONFIG.algorithm, CONFIG.to_dict()))
    return sink


def _session(sink, config=CONFIG):
    return loop.Session(config, 0, np.random.SeedSequence(config.seed).spawn(1)[0], "r", sink)


def _kp(session):
    return float(session.physics.model.actuator_gainprm[session.physics.model.name2id("left_knee_pitch",
                                                                                        "actuator"), 0])


def _told(session):
    calls = []
    for agent in session.agents.values():
        agent.world_changed = lambda calls=calls: calls.append(1)
    return calls


@pytest.fixture(scope="module")
def uninterrupted():
    """An uninterrupted 4-stride session (the change at stride 3): the sink, the kp per stride, the agents' calls."""
    sink = _sink()
    s = _session(sink)
    calls = _told(s)
    kps, states = [], {}
    for phase, stride in s.strides_left():
        s.run_stride(phase, stride)
        kps.append(_kp(s))
        states[stride] = s.checkpoint()
    return sink, kps, len(calls), states


def test_the_session_weakens_the_servo_at_its_stride_and_records_one_event(uninterrupted):
    sink, kps, calls, _ = uninterrupted
    assert kps == pytest.approx([1200.0, 1200.0, 720.0, 720.0])
    events = sink.frame("events")
    assert len(events) == 1
    row = events.iloc[0]
    assert (row.phase, row.n_strides, row.stride, row.kind) == ("learn", 4, 3, "weak_servo")
    first_step = sink.frame("steps").query("stride == 3").step.min()
    assert row.step <= first_step  # made before the stride's first tick
    assert calls == 6  # each of the six agents told once


def test_a_resumed_session_makes_the_change_again_without_a_second_event(uninterrupted):
    sink_full, _, _, states = uninterrupted
    for after in (2, 3):  # checkpoint before the change (it is made on resume, with its event) and after it
        sink = _sink()
        s = _session(sink)
        calls = _told(s)
        s.restore(states[after])
        assert _kp(s) == 1200.0  # a fresh model: the checkpoint holds no model
        for phase, stride in s.strides_left():
            s.run_stride(phase, stride)
        assert _kp(s) == pytest.approx(720.0)
        assert len(sink.frame("events")) == (1 if after == 2 else 0)
        assert len(calls) == (6 if after == 2 else 0)
        full = sink_full.frame("steps").query(f"stride > {after}").reset_index(drop=True)
        assert sink.frame("steps").reset_index(drop=True).equals(full)


def test_the_same_seed_and_config_give_the_same_tables(uninterrupted):
    sink_a = uninterrupted[0]
    sink_b = _sink()
    s = _session(sink_b)
    for phase, stride in s.strides_left():
        s.run_stride(phase, stride)
    for name in ("steps", "events", "gait"):
        a, b = sink_a.frame(name), sink_b.frame(name)
        assert len(a) and a.reset_index(drop=True).equals(b.reset_index(drop=True)), name
    episodes = [f.drop(columns="duration_s").reset_index(drop=True) for f in (sink_a.frame("episodes"),
                                                                              sink_b.frame("episodes"))]
    assert episodes[0].equals(episodes[1])


def test_new_goals_in_the_session_scales_the_walker_step(tmp_path):
    config = ExperimentConfig(strides=(2,), seed=1, vision=False, execute=False, change="new_goals",
                              new_goals_scale=0.7, change_stride=2)
    s = _session(_sink(), config)
    s.run_stride("learn", 1)
    assert wc.step_length_m(s.walker) == pytest.approx(0.15)
    s.run_stride("learn", 2)
    assert wc.step_length_m(s.walker) == pytest.approx(0.105)


def test_bad_change_options_name_the_field():
    for kw, match in [(dict(change="earthquake"), "change: unknown 'earthquake'"),
                      (dict(change="weak_servo", weak_servo_share=1.2), "weak_servo_share must lie in"),
                      (dict(weak_servo_leg="middle"), "weak_servo_leg: unknown"),
                      (dict(new_goals_scale=0.0), "new_goals_scale must lie in"),
                      (dict(change="new_goals", strides=(10, 20), change_stride=11), "change_stride 11 is past"),
                      (dict(change_stride=-1), "change_stride must be"), (dict(execute="no"), "execute must be")]:
        with pytest.raises(ValueError, match=match):
            ExperimentConfig(**kw)
    assert ExperimentConfig(change="weak_servo").change_at(25) == 13  # 0: the session's middle
    assert ExperimentConfig(change="none").change_at(25) is None


def test_the_record_command_writes_the_event_to_duckdb_and_rerun(tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text('strides = [3]\nvision = false\nexecute = false\nchange = "new_goals"\nchange_stride = 2\n')
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "biplab.record", "--config", str(toml), "--out", str(out),
                           "--run-id", "w", "--jobs", "0"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    con = duckdb.connect(str(out / "biplab.duckdb"), read_only=True)
    rows = con.execute("SELECT n_strides, phase, stride, kind, detail::VARCHAR, step FROM events").fetchall()
    first = con.execute("SELECT min(step) FROM steps WHERE stride = 2").fetchall()[0][0]
    con.close()
    assert [r[:5] for r in rows] == [(3, "learn", 2, "new_goals", '{"step_length_scale": 1.3}')]
    import rerun as rr

    store = rr.chunk.RrdReader(str(out / "runs" / "w.rrd")).stream().collect()
    log = store.reader(index="step", contents="/events").to_pandas()
    texts = [(int(s), str(t)) for s, t in zip(log.step, log["/events:TextLog:text"]) if "world changed" in str(t)]
    assert len(texts) == 1 and texts[0][0] == rows[0][5] <= first and "new_goals" in texts[0][1]


def test_a_version_2_file_gains_the_events_table(tmp_path):
    path = tmp_path / "v2.duckdb"
    DuckDBSink(path).close()
    con = duckdb.connect(str(path))
    downgrade(con, 2)
    con.close()
    with DuckDBSink(path) as db:
        assert db.upgraded_from == 2
        assert db.connection.execute("SELECT count(*) FROM events").fetchall() == [(0,)]
