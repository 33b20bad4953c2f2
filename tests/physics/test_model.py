"""The MJCF model: compiles, steps cleanly, every element named, structure pinned, and the
values written in the XML are those stickslip_mj.physics.params derives from geometry and
material."""

from __future__ import annotations

import math
import shutil

import mujoco
import numpy as np
import pytest

from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.hardware import Imperfections, ImperfectionSpread
from stickslip_mj.physics.model import CHANNELS, MODEL_DIR, ROBOT_XML, SCENE_XML, build_model
from stickslip_mj.physics.params import get_preset

OBJECTS = {
    "body": (mujoco.mjtObj.mjOBJ_BODY, "nbody"),
    "joint": (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
    "geom": (mujoco.mjtObj.mjOBJ_GEOM, "ngeom"),
    "site": (mujoco.mjtObj.mjOBJ_SITE, "nsite"),
    "actuator": (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
    "sensor": (mujoco.mjtObj.mjOBJ_SENSOR, "nsensor"),
    "camera": (mujoco.mjtObj.mjOBJ_CAMERA, "ncam"),
    "light": (mujoco.mjtObj.mjOBJ_LIGHT, "nlight"),
    "mesh": (mujoco.mjtObj.mjOBJ_MESH, "nmesh"),
    "material": (mujoco.mjtObj.mjOBJ_MATERIAL, "nmat"),
}


@pytest.mark.parametrize("path", [SCENE_XML, ROBOT_XML], ids=["scene", "robot"])
def test_xml_compiles_and_steps_without_warnings(path):
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    # Deterministic controls: a slow sinusoid on every channel.
    for _ in range(3000):
        d.ctrl[:] = 100.0 * np.sin(2 * np.pi * 200.0 * d.time + np.arange(m.nu))
        mujoco.mj_step(m, d)
    assert all(w.number == 0 for w in d.warning)
    assert np.isfinite(d.qpos).all()


@pytest.mark.parametrize("preset", ["nominal", "as-built"])
def test_presets_compile_and_step_without_warnings(preset):
    built = build_model(preset)
    m = built.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    z0 = float(d.qpos[2])
    rise = 0.0
    for _ in range(3000):
        d.ctrl[:] = 150.0 * np.sign(np.sin(2 * np.pi * 300.0 * d.time))
        mujoco.mj_step(m, d)
        rise = max(rise, float(d.qpos[2]) - z0)
    assert all(w.number == 0 for w in d.warning)
    # The feet may hop under a square wave (the contact is Hertz-stiff and lightly damped), but
    # the robot stays on them: a full 22 um stroke cannot lift the platform by more than that.
    assert rise < 22e-6


def test_every_element_is_named(nominal):
    m = nominal.model
    for kind, (obj, count) in OBJECTS.items():
        start = 1 if kind == "body" else 0  # the world body is unnamed by MuJoCo's design
        for i in range(start, getattr(m, count)):
            assert mujoco.mj_id2name(m, obj, i), f"{kind} {i} has no name"


def test_structure_counts_are_pinned(nominal):
    m = nominal.model
    # world, platform, 3 legs, 3 feet; a free joint and 2 slides per leg; 12 dof; 6 actuators
    # with first-order dynamics; geoms: platform, 4 LEDs, 3 tubes, 3 feet, plate.
    assert (m.nbody, m.njnt, m.nq, m.nv, m.nu, m.na) == (8, 7, 13, 12, 6, 6)
    assert m.ngeom == 12
    assert (m.nsensor, m.ncam, m.nmesh) == (11, 2, 3)
    assert [m.actuator(i).name for i in range(m.nu)] == list(CHANNELS)
    collide = [m.geom(i).name for i in range(m.ngeom)
               if m.geom_contype[i] or m.geom_conaffinity[i]]
    assert sorted(collide) == ["foot0", "foot1", "foot2", "plate"]


def test_xml_values_are_the_derived_parameters(nominal):
    """The XML is written with 6 significant digits, so it agrees with the derivation to 1e-5."""
    xml = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    built = nominal.model
    for field in ("body_mass", "body_inertia", "body_pos", "jnt_stiffness", "dof_damping",
                  "actuator_gainprm", "actuator_dynprm", "actuator_ctrlrange", "geom_friction",
                  "geom_solref", "geom_size", "jnt_axis", "pair_solref", "pair_solreffriction",
                  "pair_solimp", "pair_friction"):
        np.testing.assert_allclose(getattr(built, field), getattr(xml, field), rtol=1e-5,
                                   atol=1e-9, err_msg=field)
    for field in ("timestep", "impratio", "noslip_iterations", "tolerance", "cone", "solver"):
        assert getattr(built.opt, field) == getattr(xml.opt, field), field


def test_derived_tube_values_match_closed_forms():
    r = get_preset("nominal").robot
    t = r.tube
    # Euler-Bernoulli first mode of a clamped-free beam with its own mass: the lumped model
    # (modal tip mass) reproduces it exactly by construction of the 0.2427 factor, up to the ruby
    # ball, which lowers it by sqrt(m_modal / (m_modal + m_ball)).
    beam = 1.875104**2 / (2 * math.pi * t.length**2) * math.sqrt(
        t.youngs_modulus * t.second_moment / (t.density * t.section_area))
    ball = r.tip_mass - 0.2427 * t.mass
    expected = beam * math.sqrt(0.2427 * t.mass / r.tip_mass) * math.sqrt(3 / 1.875104**4
                                                                          / 0.2427)
    assert r.tip_resonance_hz == pytest.approx(expected, rel=1e-3)
    assert ball > 0
    # The drive band (<= 1.4 kHz) stays well below the tube's first resonance.
    assert r.tip_resonance_hz > 3 * 1400


def test_imperfections_are_seeded_and_bounded():
    a, b = Imperfections.draw(7), Imperfections.draw(7)
    assert a == b
    assert Imperfections.draw(8) != a
    s = ImperfectionSpread()
    assert np.all(np.abs(np.array(a.gain_scale) - 1) <= 3 * s.gain_sigma)
    assert np.all(np.abs(a.electrode_angle) <= 3 * s.angle_sigma)


def test_as_built_differs_from_nominal_where_it_should(nominal, as_built):
    n, a = nominal.model, as_built.model
    imp = as_built.preset.imperfections
    gains = a.actuator_gainprm[:, 0] / n.actuator_gainprm[:, 0]
    np.testing.assert_allclose(gains, np.repeat(imp.gain_scale, 2), rtol=1e-12)
    fr = [a.geom(f"foot{i}").friction[0] / n.geom(f"foot{i}").friction[0] for i in range(3)]
    np.testing.assert_allclose(fr, imp.friction_scale, rtol=1e-12)
    for i in range(3):
        ax_n, ax_a = n.joint(f"leg{i}_radial").axis, a.joint(f"leg{i}_radial").axis
        ang = math.atan2(np.cross(ax_n, ax_a)[2], float(np.dot(ax_n, ax_a)))
        assert ang == pytest.approx(imp.electrode_angle[i], abs=1e-9)
    np.testing.assert_allclose(a.body("platform").ipos, imp.com_offset, atol=1e-15)


def test_broken_model_file_is_one_clear_error(tmp_path):
    folder = tmp_path / "miniman3"
    shutil.copytree(MODEL_DIR, folder)
    scene = folder / "scene.xml"
    scene.write_text(scene.read_text().replace("<worldbody>", "<worldbody><bogus/>", 1))
    with pytest.raises(UserError, match="does not compile"):
        build_model("nominal", scene=scene)
    with pytest.raises(UserError, match="does not exist"):
        build_model("nominal", scene=folder / "missing.xml")


def test_unknown_preset_names_what_is_accepted():
    with pytest.raises(UserError, match="nominal, as-built"):
        get_preset("ideal")
