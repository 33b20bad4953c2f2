"""Issue 26 round 3: a fresh round of hostile inputs, counted by category and outcome.

``python benchmarks/reliability3.py [--code DIR] [--work DIR]`` runs each case as
benchmarks/reliability.py does (same outcome categories, same ``--code`` to run an older tree)
and prints, after the rows, the counts per input category: runs that cannot succeed (k),
cost guards, the run logs, resume files, team member files, paths (FIFOs, long names, special
files), the environment's keywords, options that do not apply, and Ctrl-C at seeded random
times (numpy seed 26). It first makes the resume folders reliability.py makes (about 80 s).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
from reliability import (
    CALIBRATE,
    LONG,
    ROOT,
    STUDY,
    Case,
    _edit_arrays,
    _entries,
    _member,
    _save,
    _scenario,
    _short,
    run_cases,
)

LABELS = {1: "runs that cannot succeed (k)", 2: "cost guards", 3: "run logs", 4: "resume files",
          5: "team member files", 6: "paths", 7: "environment keywords",
          8: "options that do not apply", 9: "Ctrl-C at random times"}
NAV = ["navigate", "--model", "kinematic"]
SMALL = ["--no-video", "--width", "32", "--height", "24", "--panels", "1"]


def _swap3(**replace) -> str:
    text = (ROOT / "scenarios" / "swap3.toml").read_text()
    for a, b in replace.items():
        text = text.replace(a, b)
    return text


def _log(d: Path, fmt: str) -> Path:
    _save(d / "log.npz", dict(t=np.arange(3) * 0.01, q=np.zeros((3, 3)), header=np.array(
        json.dumps(dict(format=fmt, version=2, summary={})))))
    return d / "log.npz"


def cases(work: Path) -> list[Case]:
    """Every round-3 case; ``work`` holds reliability.py's prepared resume folders."""
    out: list[Case] = []
    add = out.append

    # 1. runs that cannot succeed: k beyond what the sampled law or float64 can move with.
    for name, text, needle in (
            ("k = 1e6", _short(**{"k = 4.0": "k = 1e6"}), "<= 240"),
            ("k = 241 (bound 240)", _short(**{"k = 4.0": "k = 241"}), "<= 240"),
            ("k = 1e308", _short(**{"k = 4.0": "k = 1e308"}), "<= 240"),
            ("k = 240 (valid)", _short(**{"k = 4.0": "k = 240", "t_end = 3.0": "t_end = 0.1"}),
             ""),
            ("team k = 1e300", _swap3(**{"k = 3.0": "k = 1e300"}), "<= 230"),
            ("team k = 500", _swap3(**{"k = 3.0": "k = 500"}), "<= 230"),
            ("u_max 2 m/s, k = 4", _short(**{"u_max = [0.01, 0.01, 0.5]":
                                              "u_max = [2.0, 2.0, 0.5]"}), "<= 1.2")):
        add(Case(f"navigate {name}", 1, NAV, needle=needle, valid="valid" in name,
                 setup=lambda d, text=text: ["--scenario", str(_scenario(d, "k.toml", text)),
                                             "--out", str(d / "o"), "--no-figures"]))
    add(Case("physics navigate k = 1e6", 1, ["navigate", "--model", "physics"], needle="<= 2",
             setup=lambda d: ["--scenario", str(_scenario(d, "p.toml", (
                 ROOT / "scenarios" / "physics_short.toml").read_text().replace(
                 "k = 4.0", "k = 1e6"))), "--out", str(d / "o")]))
    add(Case("study k = 1e6", 1, STUDY[:-2], needle="<= 2", setup=lambda d: [
        "--scenario", str(_scenario(d, "p.toml", (ROOT / "scenarios" / "physics_short.toml")
                                    .read_text().replace("k = 4.0", "k = 1e6"))),
        "--out", str(d / "o")]))

    # 2. cost guards: an hour or more refused without --allow-long.
    add(Case("study --robots 100", 2, ["study", "--robots", "100"], needle="--allow-long",
             setup=lambda d: ["--out", str(d / "o")]))
    add(Case("study --robots 10000 --grid 100", 2, ["study", "--robots", "10000", "--grid",
                                                    "100"], needle="--allow-long",
             setup=lambda d: ["--out", str(d / "o")]))
    add(Case("study 40 robots on a cluster", 2, ["study", "--robots", "40", "--scheduler",
                                                 "tcp://127.0.0.1:1"], needle="--allow-long",
             setup=lambda d: ["--out", str(d / "o")]))

    # 3. the run logs a command writes, given to render.
    for fmt, needle in (("stickslip_mj.kinematic_run", "kinematic run"),
                        ("stickslip_mj.kinematic_team_run", "kinematic team run"),
                        ("stickslip_mj.control_log", "control-rate log"),
                        ("stickslip_mj.team_log", "team run")):
        add(Case(f"render a {fmt.split('.')[1]}", 3, ["render"], needle=needle,
                 setup=lambda d, fmt=fmt: [str(_log(d, fmt)), *SMALL, "--out", str(d / "o")]))

    # 4. resume files edited, replaced or swapped.
    t = "task-00000.npz"

    def resume(name, folder, argv, edit, needle):
        def setup(d: Path):
            shutil.copytree(work / folder, d / folder)
            edit(d / folder)
            return ["--resume", str(d / folder), "--out", str(d / ("o" if folder == "r"
                                                                    else "m.npz"))]
        add(Case(f"{argv[0]} resume: {name}", 4, argv, setup=setup, needle=needle))

    def header(r, **h):
        e = _entries(r / t)
        head = json.loads(str(e["header"]))
        head.update(h)
        e["header"] = np.array(json.dumps(head))
        _save(r / t, e)

    resume("empty task file", "r", STUDY, lambda r: (r / t).write_bytes(b""), "task-00000")
    resume("task version 99", "r", STUDY, lambda r: header(r, version=99), "version")
    resume("task header not JSON", "r", STUDY, lambda r: _edit_arrays(
        r, t, header=np.array("{not json")), "task-00000")
    resume("task a symlink to /dev/zero", "rc", CALIBRATE, lambda r: ((r / t).unlink(), (
        r / t).symlink_to("/dev/zero")), "task-00000")
    resume("calibrate task in a study folder", "r", STUDY, lambda r: shutil.copy(
        work / "rc" / t, r / t), "task-00000")
    resume("sweep.json not JSON", "rc", CALIBRATE, lambda r: (r / "sweep.json").write_text(
        "{"), "sweep.json")
    resume("sweep.json a list", "rc", CALIBRATE, lambda r: (r / "sweep.json").write_text(
        "[1, 2]"), "sweep.json")
    resume("sweep.json fingerprint changed", "rc", CALIBRATE, lambda r: (
        r / "sweep.json").write_text((r / "sweep.json").read_text().replace(
            '"fingerprint": "', '"fingerprint": "0')), "other settings")
    # The settings in words only name the difference; the fingerprint decides (valid).
    resume("sweep.json settings text edited (valid)", "rc", CALIBRATE, lambda r: (
        r / "sweep.json").write_text((r / "sweep.json").read_text().replace('"grid": 2',
                                                                           '"grid": 3')), "")
    out[-1].valid = True
    resume("sweep.json a FIFO", "rc", CALIBRATE, lambda r: ((r / "sweep.json").unlink(),
                                                             os.mkfifo(r / "sweep.json")),
           "sweep.json")
    out[-1].hang = True
    resume("task with an extra array", "r", STUDY, lambda r: _edit_arrays(
        r, t, extra=np.zeros(3)), "extra")

    # 5. team member files for render.
    def render(name, files, needle):
        def setup(d: Path):
            return [str(_member(d, f, m)) for f, m in files] + SMALL + ["--out", str(d / "o")]
        add(Case(f"render team: {name}", 5, ["render"], setup=setup, needle=needle))

    run = dict(robots=2, run="c" * 32)
    render("robot 0 twice", [("a_robot0.npz", dict(run, robot=0)),
                             ("b_robot0.npz", dict(run, robot=0))], "robot")
    render("robots = 0", [("z.npz", dict(robot=0, robots=0))], "robots")
    render("robot -1", [("m.npz", dict(robot=-1, robots=2))], "robot")
    render("robot 1.5", [("h.npz", dict(robot=1.5, robots=2))], "robot")
    render("robots of two presets (valid)", [("a_robot0.npz", dict(run, robot=0)),
                                             ("a_robot1.npz", dict(run, robot=1,
                                                                   preset="nominal"))], "")
    out[-1].valid = True  # each robot of a team may have its own preset

    # 6. paths: FIFOs, long and odd names, files where folders go, loops.
    def fifo_map(d: Path):
        os.mkfifo(d / "m.npz")
        return ["--map", str(d / "m.npz"), "--out", str(d / "o")]
    add(Case("FIFO as --map", 6, ["errormap", "--plane", "xy", "--grid", "3"], setup=fifo_map,
             needle="FIFO", hang=True))

    def fifo_run(d: Path):
        os.mkfifo(d / "r.npz")
        return [str(d / "r.npz"), "--out", str(d / "o")]
    add(Case("FIFO as render input", 6, ["render"], setup=fifo_run, needle="FIFO", hang=True))

    def file_out(d: Path):
        (d / "f").write_text("x")
        return ["--scenario", "short", "--out", str(d / "f")]
    add(Case("--out an existing file", 6, NAV, setup=file_out, needle="existing file"))

    def under_file(d: Path):
        (d / "f").write_text("x")
        return ["--scenario", "short", "--out", str(d / "f" / "o")]
    add(Case("--out under a file", 6, NAV, setup=under_file, needle="f"))

    def loop(d: Path):
        (d / "a.toml").symlink_to(d / "b.toml")
        (d / "b.toml").symlink_to(d / "a.toml")
        return ["--scenario", str(d / "a.toml"), "--out", str(d / "o")]
    add(Case("--scenario a symlink loop", 6, NAV, setup=loop, needle="a.toml"))
    add(Case("--scenario with a newline", 6, [*NAV, "--scenario", "sh\nort"], needle="sh"))
    add(Case("--out of 4100 bytes", 6, [*NAV, "--scenario", "short", "--out",
                                        "/".join(["b" * 200] * 20) + "/x"],
             needle="give a shorter path"))
    add(Case("--resume a long name", 6, [*STUDY, "--resume", LONG], needle="255"))
    add(Case("--scenario a folder", 6, [*NAV, "--out", "o"],
             setup=lambda d: ["--scenario", str(d)], needle="is a folder"))

    # 7. the Gymnasium environment's keywords and actions (the library: UserError).
    env = ("import numpy as np\nfrom stickslip_mj.core.errors import UserError\n"
           "from stickslip_mj import env as E\n"
           "try:\n    e = E.NavigateEnv({args})\n    e.reset(seed=0)\n{then}\n    print('ok')\n"
           "except UserError as x:\n    print('userror:', str(x))\n"
           "except Exception as x:\n    print('exc:', type(x).__name__, x)\n")
    base = "scenario='physics_short', t_end=0.03"
    for name, args, then, needle in (
            ("unknown scenario", "scenario='nope'", "", "nope"),
            ("preset 'bogus'", base + ", preset='bogus'", "", "bogus"),
            ("action 'fly'", base + ", action='fly'", "", "fly"),
            ("sensing 3", base + ", sensing=3", "", "sensing"),
            ("t_end -1", "scenario='physics_short', t_end=-1", "", "t_end"),
            ("t_end NaN", "scenario='physics_short', t_end=float('nan')", "", "t_end"),
            ("width 10**9", base + ", width=10**9, render_mode='rgb_array'", "", "width"),
            ("render_mode 'human'", base + ", render_mode='human'", "", "render_mode"),
            ("collision_penalty NaN", base + ", collision_penalty=float('nan')", "",
             "collision_penalty"),
            ("scenario k = 1e6", "scenario=K, t_end=0.03", "", "<= 2"),
            ("action of shape (2,)", base, "    e.step(np.zeros(2))", "3 finite"),
            ("action NaN", base, "    e.step(np.array([np.nan, 0.0, 0.0]))", "finite"),
            ("reset seed 'a'", base, "    e.reset(seed='a')", "seed")):
        code = env.format(args=args, then=then)
        if "K," in args:
            code = code.replace("try:", "K = 'k.toml'\nimport pathlib\npathlib.Path(K).write_"
                                "text(pathlib.Path(" + repr(str(ROOT / "scenarios" /
                                                                 "physics_short.toml"))
                                + ").read_text().replace('k = 4.0', 'k = 1e6'))\ntry:")
        add(Case(f"env: {name}", 7, code=code, needle=needle))

    # 8. options that do not apply to the run asked for.
    add(Case("kinematic --preset nominal", 8, [*NAV, "--scenario", "short", "--preset",
                                                "nominal"], needle="--preset",
             setup=lambda d: ["--out", str(d / "o")]))
    add(Case("kinematic --t-end 0.1 (valid: its duration)", 8, [
        *NAV, "--scenario", "short", "--t-end", "0.1", "--no-figures"], valid=True,
        setup=lambda d: ["--out", str(d / "o")]))
    add(Case("--workers with threads", 8, [*CALIBRATE, "--workers", "3"], needle="--workers",
             setup=lambda d: ["--out", str(d / "m.npz")]))
    add(Case("render --fps with --no-video", 8, ["render"], needle="--fps", setup=lambda d: [
        str(_member(d, "run.npz", {})), *SMALL, "--fps", "60", "--out", str(d / "o")]))
    add(Case("render --video-seconds with --no-video", 8, ["render"], needle="--video-seconds",
             setup=lambda d: [str(_member(d, "run.npz", {})), *SMALL, "--video-seconds", "5",
                              "--out", str(d / "o")]))
    add(Case("errormap --span with x-theta 0", 8, ["errormap", "--plane", "x-theta", "--grid",
                                                   "3", "--span", "0", "0.1"], needle="span",
             setup=lambda d: ["--out", str(d / "o")]))

    # 9. Ctrl-C at seeded random times (0.2-4 s: imports, loading, running, writing).
    rng = np.random.default_rng(26)
    for name, argv, extra in (
            ("navigate", [*NAV, "--scenario", "short"], ["--out"]),
            ("team navigate", [*NAV, "--scenario", "swap3"], ["--out"]),
            ("calibrate", CALIBRATE, ["--out"]),
            ("study", STUDY, ["--out"]),
            ("render", ["render", "--width", "32", "--height", "24", "--fps", "2"], ["--out"]),
            ("drive", ["drive", "--axis", "x", "--direction", "+", "--frequency", "500",
                       "--amplitude", "100", "--duration", "0.02"], ["--out"])):
        for delay in rng.uniform(0.2, 4.0, 2):
            def setup(d: Path, name=name, extra=extra):
                pre = [str(_member(d, "run.npz", {}))] if name == "render" else []
                tail = "m.npz" if name in ("calibrate", "drive") else "o"
                return [*pre, *extra, str(d / tail)]
            add(Case(f"SIGINT {name} at {delay:.2f} s", 9, argv, setup=setup,
                     signal_after=float(delay)))
    return out


if __name__ == "__main__":
    run_cases(cases, __doc__, LABELS)
