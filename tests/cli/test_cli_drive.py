"""``stickslip drive``: JSON summary, saved trajectory, and one-line refusals of bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from stickslip_mj.cli import main
from stickslip_mj.physics.trajectory import Trajectory

SHORT = ["--soft-start", "0.005", "--settle", "0.0", "--duration", "0.005"]


def test_json_summary_and_trajectory(tmp_path, capsys):
    out = tmp_path / "run.npz"
    rc = main(["drive", "--axis", "y", "--direction", "-", "--frequency", "800", "--amplitude",
               "150", "--preset", "nominal", "--json", "--out", str(out), *SHORT])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    for key in ("velocity_world", "velocity_body", "step_per_cycle_m"):
        assert key in s
    assert len(s["velocity_body"]) == 3
    assert s["velocity_body"][1] < 0  # driven along -y
    tr = Trajectory.load(out)
    assert tr.meta["axis"] == "y" and tr.meta["direction"] == -1
    assert np.isfinite(tr.pose).all()


@pytest.mark.parametrize("args,needle", [
    (["--axis", "z"], "invalid choice: 'z'"),
    (["--preset", "ideal"], "invalid choice: 'ideal'"),
    (["--frequency", "nan"], "frequency nan"),
    (["--frequency", "-5"], "frequency -5"),
    (["--amplitude", "200"], "rated range 0..150 V"),
    (["--duration", "0"], "duration 0.0"),
    (["--duration", "-1"], "duration -1.0"),
    (["--set", "robot.contact.restitution=nan"], "robot.contact.restitution = nan"),
    (["--set", "robot.contact.foot.poisson=0.5"], "robot.contact.foot.poisson = 0.5"),
    (["--set", "robot.contact.plate.youngs_modulus=-70e9"], "youngs_modulus = -70000000000.0"),
    (["--set", "robot.tube.quality_factor=inf"], "quality_factor = inf"),
    (["--set", "robot.tube.bogus=1"], "no settable field 'bogus'"),
    (["--set", "robot.friction"], "give FIELD=VALUE"),
    (["--set", "numerics.integrator=Leapfrog"], "implicitfast, Euler"),
    (["--set", "numerics.solver=Dantzig"], "Newton, CG, PGS"),
])
def test_bad_input_is_one_line_and_nonzero(args, needle, tmp_path, cli):
    # In this process (the `cli` fixture); the next test runs one case as a real process.
    base = {"--axis": "x", "--frequency": "500", "--amplitude": "100", "--duration": "0.01",
            "--preset": "nominal"}
    for k, v in zip(args[::2], args[1::2], strict=True):
        base[k] = v
    out = tmp_path / "x.npz"
    argv = [a for kv in base.items() for a in kv] + ["--out", str(out)]
    rc, _, err = cli("drive", *argv)
    assert rc not in (0, None)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert needle in lines[0]
    assert "Traceback" not in err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_bad_input_in_a_real_process_is_one_line_and_exit_2(tmp_path):
    out = tmp_path / "x.npz"
    r = subprocess.run([sys.executable, "-m", "stickslip_mj.cli", "drive", "--axis", "x",
                        "--frequency", "nan", "--amplitude", "100", "--duration", "0.01",
                        "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "frequency nan" in lines[0], r.stderr
    assert "Traceback" not in r.stderr and not list(tmp_path.iterdir())


def test_set_changes_the_physics_it_names(capsys):
    from stickslip_mj.physics.params import get_preset, override

    p = override(get_preset("nominal"), "robot.contact.restitution=0.5")
    assert p.robot.contact.restitution == 0.5
    assert p.robot.contact.foot == get_preset("nominal").robot.contact.foot
    assert p.robot.normal_damping > get_preset("nominal").robot.normal_damping
    rc = main(["drive", "--axis", "x", "--frequency", "300", "--amplitude", "150", "--preset",
               "nominal", "--set", "robot.tube.quality_factor=30", "--json", *SHORT])
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["overrides"] == ["robot.tube.quality_factor=30"]
