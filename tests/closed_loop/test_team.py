"""Several robots in one MuJoCo scene (physics.world_scene.build_team_model, closed_loop.team)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import Disc, SphereWorld
from stickslip_mj.closed_loop.logs import read_team_log
from stickslip_mj.closed_loop.scenario import load_scenario
from stickslip_mj.closed_loop.team import run_team_physics, save_team, team_presets
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.resources import scenario_path
from stickslip_mj.physics.drive import Axis, AxisCommand, Drive
from stickslip_mj.physics.model import CHANNELS
from stickslip_mj.physics.sim import Runner
from stickslip_mj.physics.trajectory import Trajectory
from stickslip_mj.physics.world_scene import build_navigation_model, build_team_model
from stickslip_mj.render.replay import check_team

WORLD = SphereWorld(Disc((0.0, 0.0), 0.06), (), 0.012)
STARTS = np.array([[-0.02, 0.0, 0.3], [0.02, 0.01, -1.0]])
DRIVE = {Axis.X: AxisCommand.stepping(1000.0, 120.0)}
CHUNK = 0.002  # s per C call


def test_team_layout_names_every_robot_apart():
    built = build_team_model(["as-built", "nominal", "as-built"], WORLD)
    m = built.model
    assert m.nu == 3 * len(CHANNELS)
    addresses = [built.address(k) for k in range(3)]
    assert [a.channels for a in addresses] == [slice(0, 6), slice(6, 12), slice(12, 18)]
    roots = {a.root for a in addresses}
    bumpers = {a.bumper for a in addresses}
    feet = {f for a in addresses for f in a.foot_sensors}
    assert len(roots) == 3 and len(bumpers) == 3 and len(feet) == 9
    assert [s.preset.name for s in built.robots] == ["as-built", "nominal", "as-built"]
    # Robot 1 is the nominal robot: its tubes have the nominal gain (no gain imperfection).
    nominal = build_navigation_model("nominal", WORLD).model
    assert np.array_equal(m.actuator("r1/leg0_radial").gainprm, nominal.actuator(
        "leg0_radial").gainprm)
    # One robot in a team scene is the navigation scene itself.
    one = build_team_model(["as-built"], WORLD).model
    ref = build_navigation_model("as-built", WORLD).model
    assert (one.nq, one.nu, one.ngeom, one.nsensordata) == (ref.nq, ref.nu, ref.ngeom,
                                                            ref.nsensordata)


def test_team_refuses_what_one_scene_cannot_hold():
    with pytest.raises(UserError, match="robots are not accepted in one scene"):
        build_team_model(["as-built"] * 11, WORLD)
    with pytest.raises(UserError, match="unknown preset"):
        build_team_model(["as-built", "no-such-robot"], WORLD)


def _drive(built, starts, commands, duration, tolerance=None, timestep_scale=1.0):
    """Poses every CHUNK, (k, nrobot, 3); robots without a command at zero volts."""
    if tolerance is not None:
        built.model.opt.tolerance = tolerance
    built.model.opt.timestep *= timestep_scale
    runner = Runner(built, record_every=50)
    runner.reset(starts)
    drives = [Drive(s.preset.robot, s.preset.amplifier) for s in built.robots]
    n = int(round(CHUNK / runner.dt))
    out = []
    for _ in range(int(round(duration / CHUNK))):
        ctrl = np.zeros((n, built.model.nu))
        for k, cmd in enumerate(commands):
            if cmd:
                ctrl[:, built.address(k).channels] = drives[k].generate(cmd, n, runner.dt)
        runner.step(ctrl[None])
        out.append(runner.all_poses(runner.batch.bind("qpos"))[0])
    return np.array(out)


def _velocity(poses, skip):
    """Mean velocity after the start-up (first ``skip`` s), (3,)."""
    k = int(round(skip / CHUNK))
    return (poses[-1] - poses[k - 1]) / ((len(poses) - k) * CHUNK)


@pytest.mark.slow
def test_robots_of_one_scene_do_not_interact():
    """A robot standing next to a driving one stays put; the driving one moves as it does alone.

    The two robots' constraints share no rows, so any interaction is numerical. Bounds:
    - the idle robot: a mechanical coupling would move it at a share of order one of the driven
      robot's speed (13 mm/s); its own zero-drive creep is below 1 um/s (docs/contact.md,
      "Creep"). It must stay below 1% of the driven robot's displacement, two orders above the
      creep and two below a coupling.
    - the driven robot: its steady velocity in the scene differs from its velocity alone by no
      more than twice the spread that numerical perturbations alone produce in the robot alone:
      the larger of two, the solver's termination (the default tolerance against 0) and the
      timestep changed by one part in 1e12 (the last-bit change of docs/solver.md). At 1 kHz
      the robot rocks, so each perturbation is one draw of that spread: on Newton the
      termination alone moved the velocity by 0.67 mm/s, on PGS by 0.29 mm/s, less than the
      1e-12 timestep change's 0.50 (docs/solver.md).
    Velocities are weighted with the 10 mm leg radius on theta (foot arcs).
    """
    duration, skip = 0.15, 0.05  # the body is at speed after about 19 ms (mu g)
    w = np.array([1.0, 1.0, 0.01])
    team = _drive(build_team_model(["as-built", "nominal"], WORLD), STARTS, [DRIVE, None],
                  duration)
    driven = team[-1, 0] - STARTS[0]
    idle = team[-1, 1] - STARTS[1]
    assert np.hypot(*driven[:2]) > 1e-3
    assert np.hypot(*idle[:2]) < 0.01 * np.hypot(*driven[:2])
    alone = _drive(build_navigation_model("as-built", WORLD), STARTS[0], [DRIVE], duration)
    exact = _drive(build_navigation_model("as-built", WORLD), STARTS[0], [DRIVE], duration,
                   tolerance=0.0)
    shifted = _drive(build_navigation_model("as-built", WORLD), STARTS[0], [DRIVE], duration,
                     timestep_scale=1 + 1e-12)
    v_team, v_alone = _velocity(team[:, 0], skip), _velocity(alone[:, 0], skip)
    spread = max(np.linalg.norm((_velocity(run[:, 0], skip) - v_alone) * w)
                 for run in (exact, shifted))
    assert spread > 0
    assert np.linalg.norm((v_team - v_alone) * w) <= 2 * spread


def test_bumpers_of_two_robots_touch():
    """Two robots driven into each other: each bumper's contact sensor fires."""
    gap = 0.0005  # m between the 13 mm platform discs
    r = 0.013
    starts = np.array([[-(r + gap / 2), 0.0, 0.0], [r + gap / 2, 0.0, np.pi]])
    built = build_team_model(["nominal", "nominal"], WORLD)
    runner = Runner(built, record_every=50, contacts=True)
    runner.reset(starts)
    drives = [Drive(s.preset.robot, s.preset.amplifier) for s in built.robots]
    n = int(round(CHUNK / runner.dt))
    touched = np.zeros(2, bool)
    for _ in range(int(round(0.1 / CHUNK))):  # 1.3 mm at 13 mm/s: the gap closes
        ctrl = np.zeros((n, built.model.nu))
        for k in range(2):  # each along its own +x, i.e. towards the other
            ctrl[:, built.address(k).channels] = drives[k].generate(DRIVE, n, runner.dt)
        chunk = runner.step(ctrl[None])
        touched |= [bool(np.any(chunk.sensordata[0, :, built.address(k).bumper] > 0))
                    for k in range(2)]
    assert touched.all()


# make test-all: a three-robot physics run, ~17 s; the other team tests stay in make test
@pytest.mark.slow
def test_swap3_on_the_physics_starts_apart_and_records_every_robot(tmp_path):
    """The first 0.3 s of swap3 on the physics: every robot heads for its goal, none touches.

    (The whole run, 20 s of three robots, takes minutes: docs/navigation.md gives it.)
    """
    scen = load_scenario("swap3", teams=True)
    res = run_team_physics(scen, "favoured", t_end=0.3)
    assert res.n_robots == 3 and not res.any_collided
    start = np.hypot(*(scen.starts[:, :2] - scen.goals[:, :2]).T)
    end = np.array([r.final_distance_m for r in res.robots])
    assert np.all(end < start)
    assert res.min_pairwise_clearance_m > 0
    s = res.summary()
    assert len(s["robots"]) == 3 and s["collided"] is False
    for key in ("final_distance_m", "time_to_100um_s", "collided", "min_clearance_m"):
        assert all(key in r for r in s["robots"])
    files = save_team(res, tmp_path, "swap3")
    assert [f.name for f in files] == ["swap3.npz", *(f"swap3_robot{i}.npz" for i in range(3))]
    log = read_team_log(files[0])
    assert log.arrays["q"].shape[1:] == (3, 3) and log.header["summary"]["collided"] is False
    # every robot's file names the same run, so render takes them as one team
    trajs = [Trajectory.load(f) for f in files[1:]]
    check_team(trajs)
    assert len({t.meta["run"] for t in trajs}) == 1 and len(trajs[0].meta["run"]) == 32


def test_the_team_scene_of_one_robot_is_the_robots_model():
    """A team of one in one scene compiles to the one robot's model, every array bit for bit.

    So the one-robot runner (closed_loop.episodes) and the team's (closed_loop.team) simulate
    the same physics for N = 1; what a team of one does not share is the team's navigation
    function's plateau (controllers.navigation) and its logs' team fields.
    """
    from controllers import MultiRobotWorld
    from stickslip_mj.closed_loop.episodes import physics_parts
    from stickslip_mj.physics.world_scene import build_team_model

    scen = load_scenario("paper_sim")
    w = scen.world
    alone = physics_parts(scen).built.model
    team = build_team_model(team_presets(scen),
                            MultiRobotWorld(w.workspace, w.obstacles, (w.robot_radius,)).worlds[0])
    team = team.model
    names = [f for f in dir(alone) if not f.startswith("_")
             and isinstance(getattr(alone, f, None), np.ndarray)]
    assert len(names) > 400
    for f in names:
        np.testing.assert_array_equal(getattr(team, f), getattr(alone, f), err_msg=f)
    assert [alone.body(i).name for i in range(alone.nbody)] == \
        [team.body(i).name for i in range(team.nbody)]


def test_a_team_of_one_on_the_team_runner_is_the_robots_episode(monkeypatch):
    """The team's runner on the scene of one robot gives the one robot's episode, bit for bit.

    Run with the team's per-robot a and hysteresis (equal to the one robot's for N = 1) and the
    team's navigation function, whose one difference from the one robot's is how log phi is
    formed: the team's exact form everywhere, the one robot's only where |log phi| < PLATEAU.
    The two forms round differently (1 ulp of log phi is enough to move a held command by 1
    ulp: measured on PGS at 0.1 s, u_y -0.0060053405650110645 against ...064), so the team's
    function is given the one robot's plateau here; everything else is the team's path.
    """
    import dataclasses

    from controllers import MultiRobotWorld, TeamNavigationFunction
    from controllers.navigation import PLATEAU, evaluate

    monkeypatch.setattr(TeamNavigationFunction, "_evaluate", lambda self, q, want_grad: evaluate(
        self._frame, q, self.k, want_grad, plateau=PLATEAU))
    from stickslip_mj.closed_loop.episodes import run_physics
    from stickslip_mj.closed_loop.scenario import PhysicsScenario

    @dataclasses.dataclass(frozen=True)
    class TeamOfOne(PhysicsScenario):
        @property
        def is_team(self) -> bool:  # the team's views (world, function) for N = 1
            return True

    scen = load_scenario("paper_sim")
    w = scen.world
    team = TeamOfOne(**{f.name: getattr(scen, f.name) for f in dataclasses.fields(scen)})
    team = dataclasses.replace(team, world=MultiRobotWorld(w.workspace, w.obstacles,
                                                           (w.robot_radius,)))
    (alone,) = run_physics(scen, ["favoured"], t_end=0.1)
    together = run_team_physics(team, "favoured", t_end=0.1).robots[0]
    for name in ("pose", "u", "direction", "distance"):
        np.testing.assert_array_equal(getattr(together, name), getattr(alone, name))


def test_the_one_runner_takes_a_team_and_refuses_one_robots_options():
    """closed_loop.episodes.run_physics is the runner for N >= 1; a preset, an obstacle kind
    and maps of one's own are one robot's, refused for a team in one line."""
    from stickslip_mj.closed_loop.episodes import run_physics

    scen = load_scenario("swap3", teams=True)
    for options in ({"preset": "nominal"}, {"obstacle_kind": "mesh"}):
        with pytest.raises(UserError, match="are one robot's") as info:
            run_physics(scen, ["favoured"], t_end=0.01, **options)
        assert "\n" not in str(info.value)
    (res,) = run_physics(scen, ["whole-space"], t_end=0.02)
    assert res.n_robots == 3 and res.label == "whole-space"


def test_physics_drive_reaches_every_robots_drive_map(monkeypatch):
    """``[physics] drive`` goes through each robot's drive map as it does for one robot."""
    import dataclasses

    from stickslip_mj.closed_loop import team

    seen = []

    def spy(kind, scenario, built, inverse):
        seen.append((kind, scenario.physics.drive, built.preset.name))
        return real(kind, scenario, built, inverse)

    real = team.drive_map
    monkeypatch.setattr(team, "drive_map", spy)
    scen = load_scenario("swap3", teams=True)
    vector = dataclasses.replace(scen, physics=dataclasses.replace(scen.physics, drive="vector"))
    run_team_physics(vector, "favoured", t_end=0.02)
    assert seen == [("favoured", "vector", "as-built")] * 3


@pytest.mark.slow  # the learned map of each of three robots: about 40 s of one core
def test_physics_drive_means_for_each_robot_what_it_means_for_one():
    """The learned whole-space map turns the same requests into other axis commands than the
    inverse map superposed (the default), so the robots' poses part after the first period."""
    import dataclasses

    scen = load_scenario("swap3", teams=True)
    learned = dataclasses.replace(scen, physics=dataclasses.replace(scen.physics,
                                                                    drive="learned"))
    runs = [run_team_physics(s, "favoured", t_end=0.03) for s in (scen, learned)]
    assert not np.array_equal(runs[0].pose, runs[1].pose)


def test_a_seeded_robot_is_calibrated_on_its_own_build(tmp_path, monkeypatch):
    """A robot with a build seed gets maps made on a model of its own build; seed 3 (the shipped
    as-built robot) and the presets use the shipped maps. (Calibrating takes minutes: faked here
    by the shipped maps, recording which build each stage was given.)"""
    from stickslip_mj.closed_loop import team
    from stickslip_mj.maps.errormap_result import shipped_constraint
    from stickslip_mj.physics.params import get_preset, robot_preset

    text = scenario_path("swap3").read_text()
    text = text.replace("goal = [0.0, -0.040, 0.0]", "goal = [0.0, -0.040, 0.0]\nseed = 5", 1)
    text = text.replace("goal = [0.034641, 0.020, 0.0]", "goal = [0.034641, 0.020, 0.0]\nseed = 3")
    path = tmp_path / "seeded.toml"
    path.write_text(text)
    scen = load_scenario(path, teams=True)
    presets = team.team_presets(scen)
    assert presets == [robot_preset(5), get_preset("as-built"), get_preset("as-built")]
    given = []

    def fake_calibrate(built, **kw):
        given.append(("calibrate", built.preset))
        return team.InverseMap.for_model(build_navigation_model("as-built", WORLD))

    def fake_constraint(built, inverse, **kw):
        given.append(("constraint", built.preset))
        return shipped_constraint("as-built")

    monkeypatch.setattr(team, "calibrate", fake_calibrate)
    monkeypatch.setattr(team, "measure_constraint", fake_constraint)
    shares = []
    res = run_team_physics(scen, "favoured", t_end=0.02, progress=shares.append)
    assert given == [("calibrate", robot_preset(5)), ("constraint", robot_preset(5))]
    assert res.extra["seeds"] == [5, 3, 3]
    assert "seed 5, calibrated here" in res.extra["u_max_source"][0]
    assert res.extra["u_max_source"][1] == "calibration"
    assert shares == sorted(shares) and shares[-1] == pytest.approx(1.0)


def test_one_camera_tells_every_robot_apart(egl):
    """One rendered picture of three robots: each robot's pattern finds that robot.

    Bounds: the camera's measured error is 25 um (x, y) and 4 mrad per frame (docs/experiment.md,
    closed_loop.camera.MEASURED_SIGMA_XY); 5 sigma, 125 um and 20 mrad, is not reached by chance
    in these 6 frames, while a robot mistaken for another is off by their spacing (>= 26 mm).
    """
    from stickslip_mj.closed_loop.camera import (
        MEASURED_SIGMA_THETA,
        MEASURED_SIGMA_XY,
        LedPattern,
        fit_pattern,
        team_cameras,
    )
    from stickslip_mj.closed_loop.scenario import CameraSettings

    built = build_team_model(["as-built"] * 3, WORLD)
    patterns = [LedPattern.from_model(built.robot_view(k)) for k in range(3)]
    # Another robot's pattern does not fit a robot's LEDs (world_scene.led3_position).
    for k in range(3):
        for j in range(3):
            assert (fit_pattern(patterns[j].xy, patterns[k].xy) is None) == (j != k)
    cams = team_cameras(CameraSettings(kind="rendered"), built, WORLD)
    poses = np.array([[0.03, 0.0, 0.4], [-0.015, 0.026, -2.0], [-0.015, -0.026, 2.8]])
    try:
        for shift in (0.0, 0.0005):  # the second frame: each robot moved 0.5 mm (gated search)
            q = built.model.qpos0.copy()
            for k in range(3):
                adr = built.address(k)
                q[adr.root:adr.root + 2] = poses[k, :2] + shift
                q[adr.root + 3:adr.root + 7] = [np.cos(poses[k, 2] / 2), 0, 0,
                                                np.sin(poses[k, 2] / 2)]
            for k, cam in enumerate(cams):
                z = cam.measure(q)
                assert z is not None
                assert np.hypot(*(z[:2] - poses[k, :2] - shift)) < 5 * MEASURED_SIGMA_XY
                assert abs(np.angle(np.exp(1j * (z[2] - poses[k, 2])))) < 5 * MEASURED_SIGMA_THETA
    finally:
        cams[0].frames.close()
