"""The lost rule: a stride whose robot walks no step of its own for ``lost_after_s`` starts the walk again."""

import numpy as np

from biplab.experiment import loop
from biplab.experiment.config import ExperimentConfig
from biplab.record import MemorySink, RunInfo


def test_a_target_out_of_sight_puts_the_robot_back_at_the_start_instead_of_searching_for_ever():
    config = ExperimentConfig(strides=(1,), seed=3, lost_after_s=12.0)
    sink = MemorySink()
    sink.wants_checkpoints = False
    sink.start_run(RunInfo("lost", 3, config.algorithm, config.to_dict()))
    session = loop.Session(config, 0, np.random.SeedSequence(3).spawn(1)[0], "lost", sink)
    label = session.physics.target_label()
    session.physics.set_object_position(label, (60.0, 0.0))  # far beyond what the torso camera can make out
    start = session.physics.torso_position()[:2].copy()
    moved = []
    reset = session._reset

    def watch(st):  # where the robot was when the rule reset it, and how long the stride had gone without a step
        moved.append((session.physics.torso_position()[:2].copy(), (st.ticks - st.own_tick) * session.dt))
        reset(st)

    session._reset = watch
    step = session._step

    def bounded(st, *args):  # without the rule the stride would never end: fail instead of hanging
        assert st.ticks * session.dt < 120.0, "the stride did not end: the lost rule did not start the walk again"
        return step(st, *args)

    session._step = bounded
    gait = session.run_stride("learn", 1)
    assert session.lost == 1 and session.falls == 0 and not gait["fell"] and gait["lost"] is True
    where, waited = moved[0]
    # it searched by turning in place (no stride step: the feet stayed near where it stood) for just over 12 s
    assert np.linalg.norm(where - start) < 0.3 and 12.0 < waited <= 12.0 + session.dt + 1e-9
    # after the reset the target lies in a new arena, in sight: both legs swung with their agents
    ep = sink.frame("episodes")
    assert sorted(zip(ep.leg, ep.joint)) == sorted((leg, j) for leg in ("left", "right") for j in ("hip", "knee",
                                                                                                       "ankle"))
    assert np.hypot(*session.physics.target_position()[:2]) < 10.0


def test_a_strides_first_contact_but_the_feet_on_the_floor_is_in_its_gait_row():
    config = ExperimentConfig(strides=(1,), seed=3, vision=False)
    sink = MemorySink()
    sink.wants_checkpoints = False
    sink.start_run(RunInfo("touch", 3, config.algorithm, config.to_dict()))
    session = loop.Session(config, 0, np.random.SeedSequence(3).spawn(1)[0], "touch", sink)
    p = session.physics
    shank = p.model.name2id("left_shank", "geom")
    ball = p.data.geom_xpos[shank] + (0.0, 0.04 + 0.1 - 0.005, 0.0)  # the red ball 5 mm into the left shank's side
    p.data.mocap_pos[p.model.body_mocapid[p.model.name2id("red_ball", "body")]] = ball
    gait = session.run_stride("learn", 1)
    # The first tick finds it: the session's clock (0 at its reset) one control tick on.
    assert gait["contact"] == "left_shank / red_ball"
    assert abs(gait["contact_s"] - session.dt) < 1e-9
    assert gait["lost"] is False
    row = sink.frame("gait").iloc[0]
    assert row.contact == "left_shank / red_ball" and not row.lost
