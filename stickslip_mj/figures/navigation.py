"""Figures 5, 6 and 7 of the paper from kinematic results: paths, log distance, actuations."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from controllers import MultiKinematicResult, MultiRobotWorld, NavigationResult, SphereWorld

MM = 1e3  # plots use millimetres


def _axes(ax: Axes | None) -> Axes:
    return ax if ax is not None else Figure(figsize=(5, 5)).add_subplot()


def plot_world(world: SphereWorld, *, ax: Axes | None = None) -> dict[str, list[Any]]:
    """Draw the workspace and obstacles, physical (solid) and inflated by the robot (dashed).

    Args:
        world: The sphere world (m; drawn in mm).
        ax: Axes to draw into; a new figure's axes if None.

    Returns:
        ``{"physical": [...patches], "inflated": [...patches]}``.
    """
    ax = _axes(ax)
    c0 = np.asarray(world.workspace.center) * MM
    phys = [Circle(c0, world.workspace.radius * MM, fill=False, color="k", lw=1.5)]
    infl = [Circle(c0, world.free_radius * MM, fill=False, color="k", ls="--", lw=0.8)]
    for ob, r in zip(world.obstacles, world.inflated_radii, strict=True):
        c = np.asarray(ob.center) * MM
        phys.append(Circle(c, ob.radius * MM, color="0.35"))
        infl.append(Circle(c, r * MM, fill=False, color="0.35", ls="--", lw=0.8))
    for patch in phys + infl:
        ax.add_patch(patch)
    _frame_workspace(ax, world)
    return {"physical": phys, "inflated": infl}


def plot_trajectory(
    world: SphereWorld, result: NavigationResult, *, ax: Axes | None = None, title: str = ""
) -> dict[str, Any]:
    """Fig. 5: the reference point's path in the world, with start and goal.

    Returns:
        ``{"world": ..., "path": Line2D, "start": Line2D, "end": Line2D}``.
    """
    ax = _axes(ax)
    out: dict[str, Any] = {"world": plot_world(world, ax=ax)}
    p = result.pose[:, :2] * MM
    (out["path"],) = ax.plot(p[:, 0], p[:, 1], lw=1.0, color="C0")
    (out["start"],) = ax.plot(p[0, 0], p[0, 1], "o", color="C2", label="start")
    (out["end"],) = ax.plot(p[-1, 0], p[-1, 1], "x", color="C3", label="end")
    ax.set_title(title)
    return out


def plot_distance(result: NavigationResult, *, ax: Axes | None = None, title: str = "") -> Any:
    """Fig. 6: log10 of the distance to the goal (m) against time (s); returns the Line2D."""
    ax = _axes(ax)
    with np.errstate(divide="ignore"):
        logd = np.log10(result.distance)
    logd = np.where(np.isfinite(logd), logd, np.nan)  # exact zeros are not drawn
    (line,) = ax.plot(result.t, logd, lw=1.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("log10 distance to goal (m)")
    ax.set_title(title)
    return line


def plot_actuations(
    result: NavigationResult, *, ax: Axes | None = None, title: str = ""
) -> dict[str, Any]:
    """Fig. 7: requested body velocities; u_x, u_y in mm/s (left), u_theta in rad/s (right).

    Returns:
        ``{"u_x": Line2D, "u_y": Line2D, "u_theta": Line2D, "twin": Axes}``.
    """
    ax = _axes(ax)
    twin = ax.twinx()
    (ux,) = ax.step(result.t, result.u[:, 0] * MM, where="post", lw=0.8, color="C0", label="u_x")
    (uy,) = ax.step(result.t, result.u[:, 1] * MM, where="post", lw=0.8, color="C1", label="u_y")
    (ut,) = twin.step(result.t, result.u[:, 2], where="post", lw=0.8, color="C2", label="u_theta")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("u_x, u_y (mm/s)")
    twin.set_ylabel("u_theta (rad/s)")
    ax.legend(handles=[ux, uy, ut], loc="upper right", fontsize="small")
    ax.set_title(title)
    return {"u_x": ux, "u_y": uy, "u_theta": ut, "twin": twin}


def navigation_figures(
    world: SphereWorld, results: Mapping[str, NavigationResult]
) -> dict[str, Figure]:
    """Figs. 5, 6, 7 with one panel per labelled result (e.g. whole-space and favoured).

    Args:
        world: The sphere world.
        results: Label -> result, drawn left to right as panels (a.), (b.), ...

    Returns:
        ``{"fig5_trajectories": Figure, "fig6_distance": Figure, "fig7_actuations": Figure}``.
    """
    n = len(results)
    figs = {
        "fig5_trajectories": Figure(figsize=(5 * n, 5), layout="constrained"),
        "fig6_distance": Figure(figsize=(5 * n, 3.5), layout="constrained"),
        "fig7_actuations": Figure(figsize=(5 * n, 3.5), layout="constrained"),
    }
    axes = {name: fig.subplots(1, n, squeeze=False)[0] for name, fig in figs.items()}
    for i, (label, res) in enumerate(results.items()):
        title = f"({chr(ord('a') + i)}.) {label}"
        plot_trajectory(world, res, ax=axes["fig5_trajectories"][i], title=title)
        plot_distance(res, ax=axes["fig6_distance"][i], title=title)
        plot_actuations(res, ax=axes["fig7_actuations"][i], title=title)
    return figs


def _frame_workspace(ax: Axes, world: SphereWorld | MultiRobotWorld) -> None:
    """Limits 5% beyond the workspace disc, equal aspect, millimetre labels."""
    c0 = np.asarray(world.workspace.center) * MM
    lim = world.workspace.radius * MM * 1.05
    ax.set_xlim(c0[0] - lim, c0[0] + lim)
    ax.set_ylim(c0[1] - lim, c0[1] + lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")


def robot_colour(i: int) -> str:
    """Robot ``i``'s colour in every figure of several robots (matplotlib's cycle, C0-C9)."""
    return f"C{i % 10}"


def plot_multi_trajectories(
    world: MultiRobotWorld, result: MultiKinematicResult, *, ax: Axes | None = None,
    title: str = "",
) -> dict[str, Any]:
    """Fig. 5 for several robots: each robot's path in its colour, its start, end and goal.

    The workspace and obstacles are drawn physical (solid); each robot's disc is drawn at its
    start (filled, faint) and at its end (outline), and its goal is a star of its colour.

    Returns:
        ``{"world": [patches], "paths": [Line2D], "goals": [Line2D], "ends": [Circle]}``.
    """
    ax = _axes(ax)
    c0 = np.asarray(world.workspace.center) * MM
    patches = [Circle(c0, world.workspace.radius * MM, fill=False, color="k", lw=1.5)]
    patches += [Circle(np.asarray(ob.center) * MM, ob.radius * MM, color="0.35")
                for ob in world.obstacles]
    for patch in patches:
        ax.add_patch(patch)
    out: dict[str, Any] = {"world": patches, "paths": [], "goals": [], "ends": []}
    for i, r in enumerate(world.radii):
        colour = robot_colour(i)
        p = result.pose[:, i, :2] * MM
        ax.add_patch(Circle(p[0], r * MM, color=colour, alpha=0.15, lw=0))
        end = Circle(p[-1], r * MM, fill=False, color=colour, lw=0.8)
        ax.add_patch(end)
        out["ends"].append(end)
        (line,) = ax.plot(p[:, 0], p[:, 1], lw=1.0, color=colour, label=f"robot {i}")
        out["paths"].append(line)
        ax.plot(p[0, 0], p[0, 1], "o", color=colour, ms=4)
        g = result.goals[i, :2] * MM
        (goal,) = ax.plot(g[0], g[1], "*", color=colour, ms=10, mec="k", mew=0.5)
        out["goals"].append(goal)
    _frame_workspace(ax, world)
    ax.legend(loc="upper right", fontsize="small")
    ax.set_title(title)
    return out


def multi_navigation_figures(
    world: MultiRobotWorld, result: MultiKinematicResult, label: str
) -> dict[str, Figure]:
    """Figs. 5, 6, 7 for one run of several robots, one colour per robot.

    Fig. 5 holds every path with a goal marker each (:func:`plot_multi_trajectories`), fig. 6
    every robot's log distance to its goal, fig. 7 one actuation panel per robot.

    Args:
        world: The shared world.
        result: The run (:func:`controllers.simulate_multi`).
        label: The title of the run (e.g. ``"kinematic_favoured"``).

    Returns:
        ``{"fig5_trajectories": Figure, "fig6_distance": Figure, "fig7_actuations": Figure}``.
    """
    n = result.n_robots
    figs = {
        "fig5_trajectories": Figure(figsize=(5.5, 5.5), layout="constrained"),
        "fig6_distance": Figure(figsize=(6, 3.5), layout="constrained"),
        "fig7_actuations": Figure(figsize=(6, 2.2 * n), layout="constrained"),
    }
    plot_multi_trajectories(world, result, ax=figs["fig5_trajectories"].add_subplot(),
                            title=label)
    ax = figs["fig6_distance"].add_subplot()
    for i in range(n):
        line = plot_distance(result.robot(i), ax=ax, title=label)
        line.set_color(robot_colour(i))
        line.set_label(f"robot {i}")
    ax.legend(loc="upper right", fontsize="small")
    for i, ax in enumerate(figs["fig7_actuations"].subplots(n, 1, squeeze=False)[:, 0]):
        plot_actuations(result.robot(i), ax=ax, title=f"{label}: robot {i}")
    return figs
