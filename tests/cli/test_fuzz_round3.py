"""Fuzz issue 26 round 3's categories: k near and past its bound, the kinematic log's entries,
the cost guards' options, and options that do not apply.

The properties are test_fuzz.py's: exit 0 or 2, no traceback, a refusal is one line, nothing
written on a refusal. Each test draws a bounded, derandomized set of examples (hypothesis), and
every example is a refusal or a load, never a run of the physics, so the file costs a few
seconds of one core.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_fuzz import ROOT, WouldRun, _would_run, fuzz

from controllers import ScenarioError, load_scenario, scenario_from_dict
from controllers.scenario import k_bound, read_toml
from stickslip_mj import cli
from stickslip_mj.cli import _cost
from stickslip_mj.cli import errormap as errormap_cmd
from stickslip_mj.closed_loop.logs import VERSION, read_kinematic_log, write_kinematic_log
from stickslip_mj.core.errors import UserError
from stickslip_mj.core.files import read_npz, write_npz
from stickslip_mj.core.sweep import parse_scheduler

SHORT = read_toml(ROOT / "scenarios" / "short.toml")
SWAP3 = read_toml(ROOT / "scenarios" / "swap3.toml")
BOUNDS = {"short": k_bound(load_scenario(ROOT / "scenarios" / "short.toml")),
          "swap3": k_bound(load_scenario(ROOT / "scenarios" / "swap3.toml"))}
K_EDGES = [1.0, 1 + 1e-12, 4.0, 50.0, 229.9, 230.0, 230.1, 239.999, 240.0, 240.001, 256.0,
           512.0, 1e6, 1e300, 1.7e308, math.nextafter(240.0, math.inf)]


@fuzz(30)
@given(k=st.sampled_from(K_EDGES) | st.floats(1.0, 1e4), team=st.booleans())
def test_k_is_refused_exactly_above_its_bound(k, team):
    name = "swap3" if team else "short"
    data = {**(SWAP3 if team else SHORT)}
    data["navigation"] = dict(data["navigation"], k=k)
    load = scenario_from_dict
    if k <= BOUNDS[name]:
        assert load(data).navigation.k == k
        return
    with pytest.raises(ScenarioError) as exc:
        load(data)
    msg = str(exc.value)
    assert f"navigation.k = {k:g} is too large" in msg and "\n" not in msg
    assert f"1 <= k <= {BOUNDS[name]:.4g}" in msg


N = 4
LOG = dict(t=np.arange(N) * 0.01, q=np.zeros((N, 3)), u=np.zeros((N, 3)),
           error=np.zeros((N, 3)), direction=np.zeros(N, int), distance=np.full(N, 0.01),
           clearance=np.full(N, 0.01), goal=np.zeros(3))
ENTRY_EDGES = {"nan": lambda a: np.full(a.shape, np.nan), "inf": lambda a: np.full(a.shape, np.inf),
               "text": lambda a: np.full(a.shape, "x"), "complex": lambda a: a + 1j,
               "short": lambda a: a[:-1] if a.ndim else a[None],
               "3-d": lambda a: a[..., None, None], "negative": lambda a: a - 5.0,
               "empty": lambda a: a[:0], "huge": lambda a: np.full(a.shape, 1e300)}


@fuzz(40)
@given(entry=st.sampled_from(sorted(LOG) + ["header-version", "missing"]),
       edge=st.sampled_from(sorted(ENTRY_EDGES)))
def test_an_edited_kinematic_log_is_refused_in_one_line(tmp_path_factory, entry, edge):
    path = write_kinematic_log(tmp_path_factory.mktemp("log") / "k.npz", LOG, {"a": 1.0})
    raw = read_npz(path, what="log", format="stickslip_mj.kinematic_run", version=VERSION)
    arrays, version = dict(raw.arrays), VERSION
    if entry == "header-version":
        version = 99
    elif entry == "missing":
        del arrays["q"]
    else:
        arrays[entry] = ENTRY_EDGES[edge](np.asarray(arrays[entry]))
    write_npz(path, raw.header["format"], version, dict(raw.header, version=version), arrays)
    try:
        data = read_kinematic_log(path)
    except UserError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
        return
    # Accepted: only an edit within the schema's ranges (a negative pose, a shifted error).
    for key, a in data.arrays.items():
        assert np.all(np.isfinite(a)), key
    assert entry in ("q", "u", "error", "goal", "clearance", "direction") and \
        edge in ("negative", "huge") and not (entry == "direction" and edge == "huge")


ERRORMAP = {"--grid": ["2", "3", "64", "65", "0"], "--axis-points": ["2", "6", "100", "101"],
            "--nthread": ["0", "1", "2"], "--scheduler": ["threads", "local",
                                                          "tcp://127.0.0.1:1"]}


def _cli(argv: list[str], capsys) -> tuple[int, str, bool]:
    """``stickslip *argv``: (exit status, stderr, reached the long job)."""
    capsys.readouterr()
    try:
        rc, ran = cli.main(argv), False
    except SystemExit as exc:
        rc, ran = exc.code, False
    except WouldRun:
        rc, ran = 0, True
    err = capsys.readouterr().err
    assert rc in (0, 2) and "Traceback" not in err, (argv, err)
    if rc == 2:
        assert err.count("\n") == 1, (argv, err)
    return rc, err, ran


@fuzz(20)
@given(data=st.data(), cost=st.sampled_from([_cost.SIM_COST_S, 60.0, 1e6]),
       allow=st.booleans(), json=st.booleans())
def test_the_cost_guard_refuses_exactly_over_an_hour(data, cost, allow, json, tmp_path_factory,
                                                      capsys, monkeypatch):
    # The long job never runs (WouldRun): an accepted vector reaches it after the guard.
    monkeypatch.setattr(errormap_cmd, "measure_errormap", _would_run)
    monkeypatch.setattr(_cost, "SIM_COST_S", cost)
    opts = {k: data.draw(st.sampled_from(v)) for k, v in ERRORMAP.items()}
    out = tmp_path_factory.mktemp("e") / "o"
    argv = ["errormap", "--plane", "xy", "--out", str(out)]
    for k, v in opts.items():
        argv += [k, v]
    workers = opts["--scheduler"] != "local" and data.draw(st.booleans())
    argv += ["--workers", "2"] * workers  # an option that does not apply: refused
    argv += ["--allow-long"] * allow + ["--json"] * json
    rc, err, ran = _cli(argv, capsys)
    assert not out.exists()
    grid, points = int(opts["--grid"]), int(opts["--axis-points"])
    if workers or not (2 <= grid <= 64 and 2 <= points <= 100):
        assert rc == 2 and "--allow-long" not in err
        return
    runs = grid ** 2 + _cost.axis_runs(points)
    sched = parse_scheduler(opts["--scheduler"], nthread=int(opts["--nthread"]))
    wall = _cost.simulated_seconds(runs) * cost / _cost.cores(sched, runs)
    if wall > _cost.MAX_COST_S and not allow:
        assert rc == 2 and "--allow-long" in err and f"({runs} runs)" in err
    else:
        printed = wall > _cost.NOTE_S and not json
        assert ran and err.startswith("estimate: errormap") == printed


@pytest.mark.parametrize("argv, needle", [
    (["navigate", "--model", "kinematic", "--scenario", "short", "--preset", "nominal"],
     "--preset nominal does not apply"),
    (["navigate", "--model", "kinematic", "--scenario", "short", "--t-end", "0.001"],
     "shorter than one control period"),
    (["navigate", "--model", "kinematic", "--scenario", "short", "--t-end", "1e300"],
     "too long a run"),
    (["render", "run.npz", "--no-video", "--fps", "5"], "--fps 5 does not apply"),
])
def test_options_that_do_not_apply(argv, needle, tmp_path, capsys):
    rc, err, _ = _cli([*argv, "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and needle in err and not (tmp_path / "o").exists()


def test_kinematic_t_end_sets_the_run(tmp_path, capsys):
    argv = ["navigate", "--model", "kinematic", "--scenario", "short", "--t-end", "0.05",
            "--no-figures", "--json", "--out", str(tmp_path / "o")]
    assert _cli(argv, capsys)[0] == 0
    log = read_kinematic_log(tmp_path / "o" / "short_kinematic_favoured.npz")
    assert log.arrays["t"][-1] == pytest.approx(0.05)


@pytest.mark.parametrize("seed", ["a", -1, True, 1.5, np.float64(2.0)])
def test_env_reset_refuses_a_seed_that_is_not_a_whole_number(seed):
    from stickslip_mj.apps.env import NavigateEnv

    env = NavigateEnv(scenario="physics_short", t_end=0.03)
    with pytest.raises(UserError, match="seed = .* is not accepted"):
        env.reset(seed=seed)
    env.reset(seed=np.int64(3))  # numpy's integers are whole numbers


def test_a_path_whose_outputs_would_pass_path_max_is_refused_first(tmp_path, capsys):
    deep = "/".join(["b" * 200] * 20) + "/x"  # every component and the text itself fit
    rc, err, _ = _cli(["navigate", "--scenario", "short", "--out", str(tmp_path / deep)],
                      capsys)
    assert rc == 2 and "give a shorter path" in err and not any(tmp_path.iterdir())


def test_a_folder_given_as_the_scenario_is_named_so(tmp_path, capsys):
    rc, err, _ = _cli(["navigate", "--scenario", str(tmp_path), "--out",
                       str(tmp_path / "o")], capsys)
    assert rc == 2 and "is a folder; give a scenario TOML file" in err
