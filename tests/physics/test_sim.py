"""The episode runner: bit-identical to a plain mj_step loop, chunking-invariant, deterministic,
and it refuses to return results from a run MuJoCo warned about."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from stickslip_mj.core.errors import SimulationError, UserError
from stickslip_mj.physics.drive import Axis, AxisCommand, Drive
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.sim import Runner, place, run_open_loop, settled_state
from stickslip_mj.physics.trajectory import Trajectory


def controls(built, n):
    drive = Drive(built.preset.robot, built.preset.amplifier)
    return drive.generate({Axis.X: AxisCommand.stepping(900, 150, 1),
                           Axis.THETA: AxisCommand.stepping(500, 80, -1)}, n,
                          built.model.opt.timestep)


def test_runner_matches_a_plain_mj_step_loop_bit_for_bit(nominal):
    m = nominal.model
    n = 3000
    ctrl = controls(nominal, n)
    runner = Runner(nominal, record_every=10)
    runner.reset()
    chunk = runner.step(ctrl)
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, settled_state(nominal), mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(m, d)
    ref = []
    for i in range(n):
        d.ctrl[:] = ctrl[i]
        mujoco.mj_step(m, d)
        if (i + 1) % 10 == 0:
            ref.append(d.qpos.copy())
    np.testing.assert_array_equal(chunk.qpos[0], np.array(ref))


def test_chunked_run_equals_one_long_run(nominal):
    ctrl = controls(nominal, 4000)
    one = Runner(nominal, record_every=5)
    one.reset()
    a = one.step(ctrl).qpos
    many = Runner(nominal, record_every=5)
    many.reset()
    b = np.concatenate([many.step(ctrl[i:i + 500]).qpos for i in range(0, 4000, 500)], axis=1)
    np.testing.assert_array_equal(a, b)  # the warm start is carried: bit-identical


def test_batched_simulations_equal_single_ones(nominal, as_built):
    cmds = [{Axis.X: AxisCommand.stepping(800, 150, 1)},
            {Axis.Y: AxisCommand.stepping(600, 100, -1)}]
    batch = run_open_loop([nominal, as_built], cmds, 0.004, nthread=2)
    single = [run_open_loop(b, c, 0.004)[0] for b, c in zip([nominal, as_built], cmds, strict=True)]
    for x, y in zip(batch, single, strict=True):
        np.testing.assert_array_equal(x.pose, y.pose)


def test_same_seed_gives_bit_identical_trajectories():
    from stickslip_mj.physics.hardware import Imperfections
    from stickslip_mj.physics.params import get_preset
    p = get_preset("nominal")
    a = build_model(p.replace(name="s", imperfections=Imperfections.draw(11), seed=11))
    b = build_model(p.replace(name="s", imperfections=Imperfections.draw(11), seed=11))
    cmd = {Axis.X: AxisCommand.stepping(700, 150, 1)}
    ta, tb = run_open_loop(a, cmd, 0.005)[0], run_open_loop(b, cmd, 0.005)[0]
    np.testing.assert_array_equal(ta.pose, tb.pose)
    np.testing.assert_array_equal(ta.leg_deflection, tb.leg_deflection)


def test_start_pose_is_a_rigid_motion_of_the_settled_state(nominal):
    s0 = settled_state(nominal)
    s1 = place(nominal, s0, (0.01, -0.02, 0.7))
    runner = Runner(nominal)
    runner.reset((0.01, -0.02, 0.7))
    np.testing.assert_allclose(runner.current_poses()[0], [0.01 + s0[1], -0.02 + s0[2], 0.7],
                               atol=1e-9)
    assert s1[3] == s0[3]  # height unchanged


def test_a_mujoco_warning_is_an_error_not_a_result(nominal):
    runner = Runner(nominal)
    runner.reset()
    runner.batch.bind("qvel")[0, 0] = np.nan
    with pytest.raises(SimulationError, match="warning|non-finite"):
        runner.step(np.zeros((100, 6)))


def test_trajectory_round_trip_and_corrupt_files(nominal, tmp_path, refuses_broken):
    (tr,) = run_open_loop(nominal, {Axis.X: AxisCommand.stepping(800, 150, 1)}, 0.002,
                          contacts=True)
    assert tr.contact_force.shape == (len(tr), 3, 3)
    # The three normal forces carry the weight (the first sample is the settled state), to
    # O(d) = 1e-3 as with frictionless feet (tests/physics/test_contact.py): the friction rows
    # carry no load at rest. (Model 0.2.0's chattering rows reported 1.0% less.) Tolerance 2 d.
    np.testing.assert_allclose(tr.contact_force[0, :, 0].sum(),
                               nominal.preset.robot.total_mass * 9.81,
                               rtol=2 * nominal.preset.numerics.contact_impedance)
    path = tr.save(tmp_path / "run.npz")
    back = Trajectory.load(path)
    np.testing.assert_array_equal(back.pose, tr.pose)
    assert back.meta["preset"] == "nominal"
    assert not list(tmp_path.glob(".*tmp"))  # nothing half-written left behind
    refuses_broken(Trajectory.load, path, keep=200)


def test_non_positive_duration_is_refused(nominal):
    with pytest.raises(UserError, match="duration"):
        run_open_loop(nominal, {}, 0.0)
