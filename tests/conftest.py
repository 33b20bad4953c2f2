"""Shared fixtures: compiled models of the presets (built once per session), the EGL check, the
console script run in this process, the refusal of broken data files."""

from __future__ import annotations

import pathlib
from collections.abc import Callable

import pytest

from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.model import build_model


@pytest.fixture(scope="session")
def nominal():
    return build_model("nominal")


@pytest.fixture(scope="session")
def as_built():
    return build_model("as-built")


@pytest.fixture(scope="session")
def egl():
    """Skip the rendering tests where EGL cannot create an OpenGL context."""
    from stickslip_mj.render import renderer as render

    try:
        ctx = render._egl_context(8, 8)
    except render.EGLUnavailableError as exc:
        pytest.skip(f"EGL cannot create an OpenGL context here: {exc}")
    ctx.free()


@pytest.fixture
def cli(capsys):
    """``stickslip ARGS`` through its entry point in this process: (exit status, stdout, stderr).

    The same code as the console script (an argparse refusal exits through SystemExit there),
    without the interpreter's start-up of a subprocess (about 3 s here); the tests that a real
    process prints no traceback keep a subprocess (e.g. tests/cli/test_cli_drive.py).
    """
    from stickslip_mj.cli import main

    def run(*args: str) -> tuple[int | None, str, str]:
        try:
            rc = main(list(args))
        except SystemExit as exc:
            rc = exc.code
        out, err = capsys.readouterr()
        return rc, out, err

    return run


@pytest.fixture
def refuses_broken(tmp_path):
    """``check(load, path, keep)``: ``load`` refuses a broken copy of the data file ``path``.

    A missing file ("does not exist"), one that is not a zip archive, and ``path`` cut to its
    first ``keep`` bytes ("corrupt"), each a :class:`~stickslip_mj.core.errors.UserError`.
    """

    def check(load: Callable[[pathlib.Path], object], path: pathlib.Path, keep: int) -> None:
        with pytest.raises(UserError, match="does not exist"):
            load(tmp_path / "none.npz")
        for name, data in (("bad.npz", b"not a zip file"),
                           ("cut.npz", pathlib.Path(path).read_bytes()[:keep])):
            (tmp_path / name).write_bytes(data)
            with pytest.raises(UserError, match="corrupt"):
                load(tmp_path / name)

    return check
