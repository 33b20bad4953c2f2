"""Issue 26's reproductions and more hostile inputs, counted by outcome (before and after a fix).

``python benchmarks/reliability.py [--code DIR] [--work DIR]`` runs every case as a subprocess of
the ``stickslip`` command line (or, for the library cases, of a few lines of Python) with
``PYTHONPATH=DIR`` (default: this checkout), so the same cases can be run on an older tree
(``git archive COMMIT | tar -x -C DIR``). It first makes the two resume folders the cases edit
(a one-robot study and a 2-point calibration: about 80 s on 2 cores), then prints one row per
case and the counts per category:

* ``refused``: exit 2 with one line and no traceback (or 130 for Ctrl-C, or the library's
  UserError), or for the few valid inputs among the cases, exit 0;
* ``traceback``: a Python traceback on stderr;
* ``crash``: another exit status (3 "simulation failed" on bad data included) or, for the
  library, another exception than UserError;
* ``accepted``: bad input taken with exit 0 (or still running, past the case's time limit, on
  a job that should have been refused before it started);
* ``hang``: still waiting on input past the time limit (a FIFO, a device);
* ``unclear``: refused, but without the words the issue asks for (a wrong or misleading line).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
STICKSLIP = [sys.executable, "-c", "import sys; from stickslip_mj.cli import main; "
                                   "sys.exit(main())"]
LONG = "a" * 300
LIMIT = 20.0  # s: the most a refusal may take (the imports take ~3 s on a loaded machine)
STUDY = ["study", "--robots", "1", "--grid", "2", "--axis-points", "2", "--t-end", "0.02",
         "--scenario", "physics_short"]
CALIBRATE = ["calibrate", "--grid", "2", "--nthread", "1"]


@dataclass
class Case:
    """One input: what to run, and what a good refusal says.

    Attributes:
        name: the row's label.
        item: the issue's item number (0: not in the issue).
        argv: the command line after ``stickslip`` (or None for ``code``).
        code: Python run with ``python -c`` for a library case; it prints ``ok``, ``userror:
            MESSAGE`` or ``exc: TYPE: MESSAGE``.
        setup: called with the case's folder before it runs; returns extra argv.
        needle: words a good refusal holds.
        valid: the input is valid (exit 0 is right).
        signal_after: send SIGINT this many seconds after the start.
        hang: a timeout means waiting on input (else: it ran a job it should have refused).
    """

    name: str
    item: int
    argv: list[str] | None = None
    code: str | None = None
    setup: object = None
    needle: str = ""
    valid: bool = False
    signal_after: float | None = None
    hang: bool = False


def _run(cmd: list[str], env: dict, cwd: Path, signal_after: float | None
         ) -> tuple[int | None, str]:
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=cwd, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        if signal_after is not None:
            try:
                proc.wait(signal_after)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=LIMIT)
        return proc.returncode, out + err
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return None, ""


def classify(case: Case, code: int | None, text: str) -> str:
    """The outcome category of one case (see the module docstring)."""
    if code is None:
        return "hang" if case.hang else "accepted"
    if "Traceback" in text:
        return "traceback"
    if case.code is not None:
        last = text.strip().splitlines()[-1] if text.strip() else ""
        if last == "ok":
            return "refused" if case.valid else "accepted"
        if last.startswith("userror:"):
            return "refused" if case.needle in last else "unclear"
        return "crash"
    if case.signal_after is not None:
        return "refused" if code in (0, 130) else "crash"
    if case.valid:
        return "refused" if code == 0 else "crash"
    if code == 0:
        return "accepted"
    if code != 2:
        return "crash"
    return "refused" if case.needle in text and text.strip().count("\n") == 0 else "unclear"


# --- editing stored files -------------------------------------------------------------------

def _entries(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _save(path: Path, entries: dict) -> None:
    with open(path, "wb") as f:
        np.savez_compressed(f, **entries)


def _edit_arrays(folder: Path, name: str, **arrays) -> None:
    path = folder / name
    e = _entries(path)
    e.update(arrays)
    _save(path, e)


def _edit_fields(folder: Path, name: str, **fields) -> None:
    path = folder / name
    e = _entries(path)
    h = json.loads(str(e["header"]))
    h["fields"].update(fields)
    e["header"] = np.array(json.dumps(h))
    _save(path, e)


def _member(folder: Path, name: str, meta_extra: dict) -> Path:
    n, dt, every = 3, 2e-6, 5
    meta = dict(dict(preset="as-built", model_hash="0" * 64, timestep=dt, record_every=every,
                     kind="closed-loop", controller="favoured", scenario="swap3"), **meta_extra)
    e = dict(t=np.arange(n) * dt * every, pose=np.zeros((n, 3)), height=np.full(n, 0.0155),
             leg_deflection=np.zeros((n, 6)), voltage=np.zeros((n, 6)),
             quat=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
             header=np.array(json.dumps(dict(format="stickslip_mj.trajectory", version=1,
                                             meta=meta))))
    _save(folder / name, e)
    return folder / name


def _scenario(folder: Path, name: str, text: str) -> Path:
    (folder / name).write_text(text)
    return folder / name


def _short(**replace) -> str:
    text = (ROOT / "scenarios" / "short.toml").read_text()
    for a, b in replace.items():
        text = text.replace(a, b)
    return text


# --- the cases --------------------------------------------------------------------------------

def cases(work: Path) -> list[Case]:
    """Every case; ``work`` holds the prepared resume folders (study ``r``, calibrate ``rc``)."""
    out: list[Case] = []

    def study(name, edit, needle="task-00000"):
        def setup(d: Path):
            shutil.copytree(work / "r", d / "r")
            edit(d / "r")
            return ["--resume", str(d / "r"), "--out", str(d / "s2"), "--json"]
        out.append(Case(f"study resume: {name}", 1, STUDY, setup=setup, needle=needle))

    t = "task-00000.npz"
    study("time [-5, 1e300]", lambda r: _edit_arrays(r, t, time_to_100um=np.array([-5.0, 1e300])))
    study("final distance NaN", lambda r: _edit_arrays(r, t, final_distance=np.full(2, np.nan)))
    study("collided as floats", lambda r: _edit_arrays(r, t, collided=np.array([0.0, 1.0])))
    study("u_limits of 2", lambda r: _edit_arrays(r, t, u_limits=np.array([0.02, 0.02])))
    study("u_max text", lambda r: _edit_arrays(r, t, u_max=np.array(["a", "b", "c"])))
    study("c_sum 2.0", lambda r: _edit_arrays(r, t, c_sum=np.array([0.5, 2.0, 0.5])))
    study("seed 5", lambda r: _edit_fields(r, t, seed=5))
    study("laws reversed", lambda r: _edit_fields(r, t, laws=["whole-space", "favoured"]))
    study("a folder", lambda r: ((r / t).unlink(), (r / t).mkdir()))
    study("unedited (valid)", lambda r: None)
    out[-1].valid = True

    def cal(name, edit, needle="task-00000"):
        def setup(d: Path):
            shutil.copytree(work / "rc", d / "rc")
            edit(d / "rc")
            return ["--resume", str(d / "rc"), "--out", str(d / "m.npz")]
        out.append(Case(f"calibrate resume: {name}", 2, CALIBRATE, setup=setup, needle=needle))

    cal("velocity truncated", lambda r: _edit_arrays(r, t, velocity=np.zeros((2, 3))))
    cal("velocity text", lambda r: _edit_arrays(r, t, velocity=np.full((4, 3), "x")))
    cal("a folder", lambda r: ((r / t).unlink(), (r / t).mkdir()))
    cal("repeat NaN", lambda r: _edit_arrays(r, t, repeat=np.full((4, 3), np.nan)))
    cal("step x1.5", lambda r: _edit_arrays(
        r, t, step_per_cycle=1.5 * _entries(r / t)["step_per_cycle"]))
    cal("sweep.json a folder", lambda r: ((r / "sweep.json").unlink(),
                                          (r / "sweep.json").mkdir()), needle="sweep.json")
    out[-1].item = 0
    cal("task file truncated", lambda r: (r / t).write_bytes((r / t).read_bytes()[:100]))
    out[-1].item = 0

    small = ["--no-video", "--width", "32", "--height", "24", "--panels", "1"]

    def render(name, files, needle, item=3):
        def setup(d: Path):
            return [str(_member(d, f, m)) for f, m in files] + small + ["--out", str(d / "o")]
        out.append(Case(f"render: {name}", item, ["render"], setup=setup, needle=needle))

    render("robots of two runs", [("a_robot0.npz", dict(robot=0, robots=2, run="a" * 32)),
                                  ("b_robot1.npz", dict(robot=1, robots=2, run="b" * 32,
                                                        controller="whole-space"))],
           "another run")
    render("robot 5 of 3", [("five.npz", dict(robot=5, robots=3))], "robot")
    render("robot 1 of 3 alone", [("one.npz", dict(robot=1, robots=3))], "every robot")

    for name, argv in (
            ("--scenario", ["navigate", "--model", "kinematic", "--scenario", LONG]),
            ("--out", ["navigate", "--model", "kinematic", "--scenario", "short", "--out",
                       f"x/{LONG}"]),
            ("study --scenario", ["study", "--scenario", f"{LONG}.toml"]),
            ("--resume", ["calibrate", "--resume", LONG]),
            ("--map", ["errormap", "--plane", "xy", "--grid", "3", "--map", f"{LONG}.npz"]),
            ("render input", ["render", f"{LONG}.npz"]),
            ("drive --out", ["drive", "--axis", "x", "--direction", "+", "--frequency", "500",
                             "--amplitude", "100", "--duration", "0.01", "--out",
                             f"{LONG}.npz"]),
            ("demo --out", ["demo", "--out", LONG])):
        out.append(Case(f"long path: {name}", 4, argv, needle="255"))

    for delay in (0.3, 0.8, 1.5):
        out.append(Case(f"SIGINT at {delay} s", 5, ["navigate", "--model", "kinematic",
                                                     "--scenario", "short"],
                        setup=lambda d: ["--out", str(d / "o")], signal_after=delay))

    def fifo(d: Path):
        os.mkfifo(d / "s.toml")
        return ["--scenario", str(d / "s.toml"), "--out", str(d / "o")]
    out.append(Case("FIFO as --scenario", 6, ["navigate", "--model", "kinematic"], setup=fifo,
                    needle="FIFO", hang=True))
    out.append(Case("render 864,000 frames", 6, ["render"], setup=lambda d: [
        str(_member(d, "run.npz", {})), "--fps", "240", "--video-seconds", "3600", "--width",
        "32", "--height", "24", "--out", str(d / "o")], needle="frames"))
    out.append(Case("navigate k = 1e6", 6, ["navigate", "--model", "kinematic"], setup=lambda d: [
        "--scenario", str(_scenario(d, "k.toml", _short(**{"k = 4.0": "k = 1e6"}))),
        "--out", str(d / "o")], needle="k"))
    out.append(Case("team k = 1e300", 6, ["navigate", "--model", "kinematic"], setup=lambda d: [
        "--scenario", str(_scenario(d, "k.toml", (ROOT / "scenarios" / "swap3.toml").read_text()
                                    .replace("k = 3.0", "k = 1e300"))),
        "--out", str(d / "o")], needle="k"))

    env = ("import numpy as np\nfrom stickslip_mj.core.errors import UserError\n"
           "from stickslip_mj import env as E\n"
           "try:\n    e = E.NavigateEnv(scenario='physics_short', t_end=0.03{kw})\n"
           "    e.reset(seed=0)\n{then}\n    print('ok')\n"
           "except UserError as x:\n    print('userror:', str(x))\n"
           "except Exception as x:\n    print('exc:', type(x).__name__, x)\n")
    for name, kw, then, needle in (
            ("width = 0, render", ", width=0, render_mode='rgb_array'", "    e.render()", "width"),
            ("nthread = -1", ", nthread=-1", "", "nthread"),
            ("t_end = True", "", "", "t_end"),  # t_end=0.03 replaced below
            ("velocity = 'no'", ", velocity='no'", "", "velocity"),
            ("action 1e-308", "", "    e.step(np.array([1e-308, 0.0, 0.0]))", ""),
            ("complex action", "", "    e.step(np.array([0.5 + 1j, 0.0, 0.0]))", "dtype")):
        code = env.format(kw=kw, then=then)
        if name == "t_end = True":
            code = code.replace("t_end=0.03", "t_end=True")
        out.append(Case(f"env: {name}", 7, code=code, needle=needle,
                        valid=name == "action 1e-308"))

    maps = ("import numpy as np, shutil, zipfile, warnings\n"
            "from stickslip_mj.core.errors import UserError\n"
            "from stickslip_mj.core.files import shipped\n"
            "from stickslip_mj.physics.model import build_model\n"
            "from stickslip_mj.maps.calibration import InverseMap\n"
            "from stickslip_mj.maps.whole_space import WholeSpaceData, favoured_set\n"
            "def rewrite(src, dst, **a):\n"
            "    with np.load(src) as z: e = {{k: z[k] for k in z.files}}\n"
            "    e.update(a)\n"
            "    with open(dst, 'wb') as f: np.savez_compressed(f, **e)\n"
            "    return dst\n"
            "b = build_model('as-built')\nW, M = shipped('whole', 'as-built'), "
            "shipped('map', 'as-built')\n"
            "with np.load(W) as z: w = {{k: z[k] for k in z.files}}\n"
            "with np.load(M) as z: m = {{k: z[k] for k in z.files}}\n"
            "try:\n{body}\n    print('ok')\n"
            "except UserError as x:\n    print('userror:', str(x))\n"
            "except Exception as x:\n    print('exc:', type(x).__name__, x)\n")
    for name, body, needle in (
            ("whole u_scale 0", "    s = w['u_scale'].copy(); s[0] = 0\n"
             "    d = WholeSpaceData.load(rewrite(W, 'x.npz', u_scale=s)); favoured_set(d)",
             "u_scale"),
            ("frequency int64", "    InverseMap.load(rewrite(M, 'x.npz', frequency="
             "m['frequency'].astype(np.int64)), b)", "frequency"),
            ("frequency float32", "    InverseMap.load(rewrite(M, 'x.npz', frequency="
             "m['frequency'].astype(np.float32)), b)", "frequency"),
            ("frequency x1.5", "    InverseMap.load(rewrite(M, 'x.npz', frequency="
             "1.5 * m['frequency']), b)", "frequency"),
            ("requested/performed swapped", "    WholeSpaceData.load(rewrite(W, 'x.npz', "
             "requested=w['performed'], performed=w['requested']))", "requested"),
            ("duplicated zip entry", "    import io\n    shutil.copy(M, 'x.npz')\n"
             "    buf = io.BytesIO(); np.save(buf, m['frequency'])\n"
             "    with zipfile.ZipFile('x.npz', 'a') as z, warnings.catch_warnings():\n"
             "        warnings.simplefilter('ignore')\n"
             "        z.writestr('frequency.npy', buf.getvalue())\n"
             "    InverseMap.load('x.npz', b)", "more than once"),
            ("foreign map hint", "    InverseMap.load(M, build_model('nominal'))", "reinstall")):
        out.append(Case(f"map: {name}", 8, code=maps.format(body=body), needle=needle))

    out.append(Case("calibrate --space whole --grid 1e6", 9,
                    ["calibrate", "--space", "whole", "--grid", "1000000"],
                    setup=lambda d: ["--out", str(d / "w.npz")], needle="--grid"))
    out.append(Case("calibrate --space axes --drive superpose", 9,
                    ["calibrate", "--space", "axes", "--drive", "superpose", "--grid", "2"],
                    setup=lambda d: ["--out", str(d / "m.npz")], needle="--drive"))
    out.append(Case("study, scenario preset nominal", 9, STUDY[:-2], setup=lambda d: [
        "--scenario", str(_scenario(d, "n.toml", (ROOT / "scenarios" / "physics_short.toml")
                                    .read_text() + '\n[physics]\npreset = "nominal"\n')),
        "--out", str(d / "o")], needle="preset"))

    head = _short().split("[robot]")[0]
    out.append(Case("robots = [] (study)", 10, ["study"], setup=lambda d: [
        "--scenario", str(_scenario(d, "e.toml", "robots = []\n" + head)),
        "--out", str(d / "o")], needle="robots = []"))
    out.append(Case("robots = ['a'] (study)", 10, ["study"], setup=lambda d: [
        "--scenario", str(_scenario(d, "e.toml", 'robots = ["a"]\n' + head)),
        "--out", str(d / "o")], needle="robots = ['a']"))

    def bom(d: Path):
        (d / "b.toml").write_bytes(b"\xef\xbb\xbf" + _short().encode())
        return ["--scenario", str(d / "b.toml"), "--out", str(d / "o")]
    out.append(Case("BOM scenario (valid)", 10, ["navigate", "--model", "kinematic"], setup=bom,
                    valid=True))
    out.append(Case("--scenario ''", 10, ["navigate", "--model", "kinematic", "--scenario", ""],
                    needle="''"))
    out.append(Case("--map DIR", 10, ["errormap", "--plane", "xy", "--grid", "3"],
                    setup=lambda d: ["--map", str(d), "--out", str(d / "o")], needle="folder"))

    def log(d: Path):
        _save(d / "k.npz", dict(t=np.zeros(2), header=np.array(json.dumps(
            dict(format="stickslip_mj.kinematic_run", version=1)))))
        return [str(d / "k.npz"), "--out", str(d / "o")]
    out.append(Case("render a kinematic log", 10, ["render"], setup=log, needle="kinematic run"))

    # Beyond the issue: devices and special files on every path option.
    for name, argv in (("--scenario /dev/zero", ["navigate", "--model", "kinematic",
                                                 "--scenario", "/dev/zero"]),
                       ("--map /dev/zero", ["errormap", "--plane", "xy", "--grid", "3", "--map",
                                            "/dev/zero"]),
                       ("render /dev/zero", ["render", "/dev/zero"]),
                       ("--resume /dev/null", [*CALIBRATE, "--resume", "/dev/null"]),
                       ("--out /dev/null", ["drive", "--axis", "x", "--direction", "+",
                                            "--frequency", "500", "--amplitude", "100",
                                            "--duration", "0.01", "--out", "/dev/null"])):
        out.append(Case(f"device: {name}", 0, argv, needle="/dev/", hang=True))
    return out


def prepare(work: Path, env: dict) -> None:
    """The two resume folders the cases edit, made by the code under test."""
    for argv, folder in ((STUDY + ["--out", str(work / "s1")], "r"),
                         (CALIBRATE + ["--out", str(work / "m0.npz")], "rc")):
        if not (work / folder).is_dir():
            subprocess.run([*STICKSLIP, *argv, "--resume", str(work / folder)], env=env,
                           check=True, capture_output=True, cwd=work)


CATEGORIES = ("refused", "traceback", "crash", "accepted", "hang", "unclear")


def run_cases(make_cases, doc: str, labels: dict[int, str] | None = None) -> None:
    """Run every case of ``make_cases(work)`` and print the rows and the counts per category."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--code", default=str(ROOT), help="the source tree to test")
    ap.add_argument("--work", default=None, help="folder for the prepared resume folders")
    ap.add_argument("--only", default=None, help="run only the cases whose name holds this")
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=args.code, MPLBACKEND="Agg",
               MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    work = Path(args.work or tempfile.mkdtemp(prefix="reliability-"))
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    prepare(work, env)
    counts: dict[str, int] = {}
    by_item: dict[int, dict[str, int]] = {}
    for k, case in enumerate(make_cases(work)):
        if args.only is not None and args.only not in case.name:
            continue
        d = Path(tempfile.mkdtemp(prefix=f"case{k}-", dir=work))
        extra = case.setup(d) if case.setup else []
        cmd = [sys.executable, "-c", case.code] if case.code else [*STICKSLIP, *case.argv,
                                                                    *extra]
        code, text = _run(cmd, env, d, case.signal_after)
        got = classify(case, code, text)
        counts[got] = counts.get(got, 0) + 1
        row = by_item.setdefault(case.item, {})
        row[got] = row.get(got, 0) + 1
        last = (text.strip().splitlines() or [""])[-1][:110]
        print(f"{case.item:>2}  {case.name:<42} {got:<10} {code!s:>4}  {last}", flush=True)
        shutil.rmtree(d, ignore_errors=True)
    print(f"\n{sum(counts.values())} cases in {time.perf_counter() - t0:.0f} s ({args.code}):")
    for cat in CATEGORIES:
        print(f"  {cat:<10} {counts.get(cat, 0)}")
    if labels:
        print("\n| category | " + " | ".join(CATEGORIES) + " |")
        print("|---" * (len(CATEGORIES) + 1) + "|")
        for item, row in sorted(by_item.items()):
            print(f"| {labels.get(item, item)} | "
                  + " | ".join(str(row.get(c, 0)) for c in CATEGORIES) + " |")


def main() -> None:
    """Run every case and print the rows and the counts per category."""
    run_cases(cases, __doc__)


if __name__ == "__main__":
    main()
