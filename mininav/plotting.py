"""Figures in the spirit of Fig. 1-3 of the paper (needs the ``plot`` extra: matplotlib).

matplotlib is imported inside the functions, so ``import mininav`` never needs it.

* :func:`plot_trajectory` - the figure of Fig. 2/3: obstacles (black), path
  (red), the output trajectory ``z(t)`` (blue), the safe level sets (cyan) at a
  few instants, and below it the inputs, ``tau`` and the tube ``V <= d`` over
  time.
* :func:`plot_comparison` - several runs on the same scene, side by side, with
  their clearances over time (for instance a naive nominal and its filtered
  version).
* :func:`plot_crowd_frames` - a strip of frames of one run among people that
  move (:func:`mininav.scenarios.crowd`): the people, the robot and its trail
  at a few instants.
* :func:`plot_scene` and :func:`plot_level_sets` - the building blocks, to draw
  into your own axes.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ExtraNotInstalledError, InvalidArgumentError, MininavError

__all__ = [
    "plot_trajectory",
    "plot_comparison",
    "plot_crowd_frames",
    "crowd_frame_times",
    "plot_scene",
    "plot_level_sets",
    "level_set_times",
]

#: Colours of the paper's figures.
OBSTACLE, PATH, TRAJECTORY, LEVEL_SET = "black", "tab:red", "tab:blue", "c"
#: The cells a map file left unknown: neither wall (black) nor free (white).
UNKNOWN = "0.6"
#: People (:func:`plot_crowd_frames`): apart, and in contact with the robot.
PERSON, CONTACT = "tab:orange", "red"

#: Input labels [units] of the shipped systems, by class name.
_INPUT_LABELS = {
    "DoubleIntegrator": lambda m: [f"$u_{i + 1}$ [m/s$^2$]" for i in range(m)],
    "Unicycle": lambda m: ["$v$ [m/s]", r"$\omega$ [rad/s]"],
    "ExtendedUnicycle": lambda m: ["$a$ [m/s$^2$]", "$q$ [rad/s$^2$]"],
}


def _pyplot():
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ExtraNotInstalledError(
            f"mininav.plotting needs matplotlib, which is not installed: pip install 'mininav[plot]' ({exc})"
        ) from exc
    return plt


def _check_planar(obstacles, path) -> None:
    if path.dim != 2 or (len(obstacles) and obstacles.dim != 2):
        raise InvalidArgumentError(
            f"the scene must be planar (p = 2) to be drawn in the plane, got a path in R^{path.dim}; "
            "plot the trajectory's coordinates yourself for p != 2"
        )


def _bounds(path, obstacles, z=None, margin: float = 0.35):
    pts = [path.points]
    box = obstacles.extent() if len(obstacles) else None
    if box is not None:
        pts += [np.asarray(box[0])[None, :], np.asarray(box[1])[None, :]]
    if z is not None:  # the trajectory too, so that a run leaving the scene's box is not cropped
        pts.append(np.asarray(z)[:, :2])
    allp = np.vstack(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    lo, hi = allp.min(axis=0) - margin, allp.max(axis=0) + margin
    return lo, hi


def _unknown_cells(obstacles):
    """The grids inside ``obstacles`` (through unions and inflations) that know their unknown cells."""
    unknown = getattr(obstacles, "unknown", None)
    if isinstance(unknown, np.ndarray) and unknown.shape == getattr(obstacles, "shape", None):
        yield obstacles
    for part in getattr(obstacles, "parts", ()):
        yield from _unknown_cells(part)
    base = getattr(obstacles, "base", None)
    if base is not None:
        yield from _unknown_cells(base)


def _draw_unknown(ax, obstacles, label: bool) -> None:
    """Shade the cells a map file left unknown (:data:`UNKNOWN`, over the walls' black)."""
    from matplotlib.colors import ListedColormap

    for k, grid in enumerate(g for g in _unknown_cells(obstacles) if g.unknown.any()):
        (x0, y0), (x1, y1) = grid.extent()
        ax.imshow(
            grid.unknown.astype(float),
            origin="lower",
            extent=(x0, x1, y0, y1),
            cmap=ListedColormap([(1, 1, 1, 0), UNKNOWN]),
            vmin=0.0,
            vmax=1.0,
            interpolation="nearest",
            zorder=3.1,
        )
        if label and k == 0:
            ax.plot([], [], "s", color=UNKNOWN, label=f"unknown (as {grid.outside})")


def plot_scene(ax, path, obstacles, *, label: bool = True, bounds=None) -> None:
    """Draw the obstacles (black; a map's unknown cells grey), the path (red) and its endpoint ``s*``.

    Parameters
    ----------
    ax : matplotlib Axes
    path : Path
        Planar (p = 2).
    obstacles : Obstacles
        A planar set: discs (Fig. 1), polygons, points, or an occupancy grid, whose cells the map
        file left unknown are shaded :data:`UNKNOWN` with their own legend entry.
    label : bool
        Add legend labels.
    bounds : ((xmin, ymin), (xmax, ymax)), optional
        Axis limits; default: the scene with a margin.
    """
    _pyplot()
    _check_planar(obstacles, path)
    if len(obstacles):
        obstacles.draw(
            ax, facecolor=OBSTACLE, edgecolor=OBSTACLE, zorder=3, label="obstacles" if label else None
        )
    _draw_unknown(ax, obstacles, label)
    ax.plot(
        path.points[:, 0],
        path.points[:, 1],
        color=PATH,
        lw=1.6,
        zorder=2,
        label="path $s(\\tau)$" if label else None,
    )
    ax.plot(
        *path.endpoint,
        marker="*",
        ms=11,
        color=PATH,
        zorder=4,
        ls="none",
        label="endpoint $s^*$" if label else None,
    )
    lo, hi = _bounds(path, obstacles) if bounds is None else (np.asarray(bounds[0]), np.asarray(bounds[1]))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("$z_1$ [m]")
    ax.set_ylabel("$z_2$ [m]")


def level_set_times(traj, n: int = 6) -> np.ndarray:
    """Sample indices of ``n`` instants spread over the interesting part of a run.

    The instants are evenly spaced from 0 to the time ``tau`` first reaches
    ``T`` (or the end of the run if it never does), as the paper's snapshots
    "taken once every couple of seconds".
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InvalidArgumentError(f"n_level_sets must be an integer >= 0, got {n!r}")
    if n == 0:
        return np.zeros(0, dtype=int)
    t_end = traj.time_tau_reached() if hasattr(traj, "time_tau_reached") else float("nan")
    if not math.isfinite(t_end) or t_end <= traj.t[0]:
        t_end = float(traj.t[-1])
    targets = np.linspace(float(traj.t[0]), t_end, n)
    idx = np.searchsorted(traj.t, targets).clip(0, len(traj.t) - 1)
    return np.unique(idx)


def plot_level_sets(ax, traj, controller, indices, *, resolution: int = 300, label: bool = True) -> int:
    """Draw the safe sets ``{q : eta_ze(q) <= d}`` (cyan) at the samples ``indices`` (Def. 2).

    At sample ``i`` the reference is ``ze = s(tau_i)``, and the contour
    ``eta_ze(q) = d_i`` of the certificate's projection (eq. 25; eq. 27 for
    the quadratic certificate, eq. 30 at the state's heading for the
    unicycles) is drawn with the reference point as a cyan dot.  A
    certificate without ``eta`` is drawn with its ``radial_level``
    (``g(|q - ze|) = d``), or else with ``V_ze`` itself over the states
    that share the current state but for their output.  With the
    heading-free level ``d_rot`` of NOTES E6 this is the set of positions at
    the current heading; the projection over every heading is the disc of
    radius ``dist(ze, O)``, which contains it.

    Parameters
    ----------
    ax : matplotlib Axes
        Its current limits set the grid.
    traj : Trajectory
    controller : PathFollowingController
        Gives ``path`` and ``certificate``.
    indices : sequence of int
        Sample indices of ``traj``.
    resolution : int
        Grid points along the longer side.
    label : bool
        Add a legend label.

    Returns
    -------
    int
        The number of level sets drawn (an infinite ``d``, with no obstacles,
        is skipped).
    """
    cert, path = controller.certificate, controller.path
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    nx = int(resolution)
    ny = max(20, int(round(nx * (y1 - y0) / max(x1 - x0, 1e-12))))
    gx, gy = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    drawn = 0
    for i in indices:
        d = float(traj.d[i])
        if not math.isfinite(d) or d <= 0.0:
            continue
        ze = path(float(traj.tau[i]))
        eta = _projection(cert, controller, grid, ze, np.asarray(traj.x[i], dtype=float)).reshape(gx.shape)
        ax.contour(gx, gy, eta, levels=[d], colors=LEVEL_SET, linewidths=1.2, zorder=1)
        ax.plot(*ze, "o", color=LEVEL_SET, ms=3.5, zorder=1)
        drawn += 1
    if drawn and label:
        ax.plot([], [], color=LEVEL_SET, lw=1.2, label=r"safe sets $\eta_{z_e}(q) \leq d$")
    return drawn


def _overrides(cert, name: str) -> bool:
    from .model.certificates.base import Certificate

    return getattr(type(cert), name, None) is not getattr(Certificate, name, None)


def _projection(cert, controller, grid, ze, x) -> np.ndarray:
    """The function whose ``d``-contour is the safe set at ``x``: ``eta_ze`` when the certificate has one,
    else its radial level ``g(|q - ze|)``, else ``V_ze`` itself at the states that move ``x``'s output to
    each grid point (through the pseudo-inverse of ``dh/dx``, exact for a linear output)."""
    if _overrides(cert, "eta"):
        try:
            return np.asarray(cert.eta(grid, ze, x), dtype=float)
        except NotImplementedError:
            pass
    if _overrides(cert, "radial_level"):
        g = cert.radial_level(np.hypot(grid[:, 0] - ze[0], grid[:, 1] - ze[1]))
        if g is not None:
            return np.asarray(g, dtype=float)
    system = controller.system
    n, z = system.n, system.h(x)
    J = np.empty((system.p, n))
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = 1e-6
        J[:, j] = (system.h(x + dx) - system.h(x - dx)) / 2e-6
    X = x + (grid - z) @ np.linalg.pinv(J).T
    V, _, _ = cert.evaluate_batch(X, np.broadcast_to(ze, grid.shape).copy())
    return np.asarray(V, dtype=float)


def _input_labels(system, m: int) -> list[str]:
    fn = _INPUT_LABELS.get(type(system).__name__)
    labels = fn(m) if fn is not None else None
    if labels is None or len(labels) != m:
        labels = [f"$u_{i + 1}$" for i in range(m)]
    return labels


def _collisions(ax, z, clearance) -> None:
    bad = np.asarray(clearance) < 0
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        ax.plot(z[k, 0], z[k, 1], "X", color="magenta", mec="black", ms=11, zorder=6, label="first collision")


def plot_trajectory(
    traj,
    controller,
    path: str | None = None,
    *,
    n_level_sets: int = 6,
    ax=None,
    title: str | None = None,
    resolution: int = 300,
    dpi: int = 130,
):
    """The figure of Fig. 2/3: the run in the plane, then the inputs, ``tau`` and the tube over time.

    Top: obstacles (black), path (red), ``z(t)`` (blue) and the safe level
    sets ``{q : eta_ze(q) <= d}`` (cyan, Def. 2) at ``n_level_sets`` instants
    (see :func:`level_set_times`).  Bottom: the inputs ``u(t)``, the path
    parameter ``tau(t)`` with its target ``T`` (eq. 19), and ``V`` against the
    safe level ``d`` (the state is in the safe tube while ``V <= d``).

    Parameters
    ----------
    traj : Trajectory
        From :func:`mininav.simulate`.
    controller : PathFollowingController
        The controller that produced ``traj`` (its path, obstacles and
        certificate are drawn).
    path : str or path-like, optional
        Write the figure there (PNG, or any format matplotlib infers from the
        suffix).
    n_level_sets : int
        How many cyan level sets (6); 0 draws none.
    ax : matplotlib Axes, optional
        Draw only the plane panel into these axes (no time panels).
    title : str, optional
        Figure title; default: the system's name and the controller's mode.
    resolution : int
        Grid points along the longer side for the level sets.
    dpi : int
        Resolution of the written file.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    InvalidArgumentError
        The scene is not planar, or ``n_level_sets`` is not an integer >= 0.
    """
    plt = _pyplot()
    for name in ("path", "obstacles", "certificate", "system"):
        if not hasattr(controller, name):
            raise InvalidArgumentError(
                "controller must be the PathFollowingController that produced traj, "
                f"got {type(controller).__name__}"
            )
    if not hasattr(traj, "z") or len(traj.t) == 0:
        raise InvalidArgumentError("traj must be a non-empty Trajectory from mininav.simulate")
    idx = level_set_times(traj, n_level_sets)
    _check_planar(controller.obstacles, controller.path)
    lo, hi = _bounds(controller.path, controller.obstacles, traj.z)
    if ax is None:
        span = hi - lo
        width = 11.0
        top = min(max((width - 2.6) * span[1] / span[0], 2.4), 6.5) + 0.7
        fig = plt.figure(figsize=(width, top + 3.0), layout="constrained")
        grid = fig.add_gridspec(2, 3, height_ratios=[top, 3.0])
        ax = fig.add_subplot(grid[0, :])
        time_axes = [fig.add_subplot(grid[1, k]) for k in range(3)]
    else:
        fig, time_axes = ax.figure, None
    plot_scene(ax, controller.path, controller.obstacles, bounds=(lo, hi))
    plot_level_sets(ax, traj, controller, idx, resolution=resolution)
    ax.plot(traj.z[:, 0], traj.z[:, 1], color=TRAJECTORY, lw=1.6, zorder=5, label="trajectory $z(t)$")
    ax.plot(*traj.z[0, :2], "o", color=TRAJECTORY, ms=5, zorder=5)
    _collisions(ax, traj.z, traj.clearance)
    if time_axes is None:
        ax.legend(loc="best", fontsize=8, framealpha=0.9)
    else:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, borderaxespad=0.0)
    if title is None:
        mode = (
            "explicit law"
            if getattr(controller, "solver", None) is None
            else f"QP filter ({controller.solver})"
        )
        title = (
            f"{controller.system.name}: {mode}, min clearance {np.min(traj.clearance):.3f} m, "
            f"final error {np.linalg.norm(traj.z[-1] - controller.path.endpoint):.2g} m"
        )
    if time_axes is None:
        ax.set_title(title, fontsize=10)
    else:
        fig.suptitle(title, fontsize=11)
        _time_panels(time_axes, traj, controller)
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig


def _time_panels(axes, traj, controller) -> None:
    ax_u, ax_tau, ax_v = axes
    labels = _input_labels(controller.system, traj.u.shape[1])
    for k in range(traj.u.shape[1]):
        ax_u.plot(traj.t, traj.u[:, k], lw=1.1, label=labels[k])
    ax_u.set_xlabel("t [s]")
    ax_u.set_title("inputs $u(t)$", fontsize=10)
    ax_u.legend(fontsize=8)
    ax_u.grid(alpha=0.3)
    T = controller.path.length
    ax_tau.plot(traj.t, traj.tau, color="tab:green", lw=1.4, label=r"$\tau(t)$")
    ax_tau.axhline(T, color="gray", ls="--", lw=1, label=f"T = {T:.3g} (path length)")
    ax_tau.axhline(2 * T, color="gray", ls=":", lw=1, label="2T (cap of eq. 19)")
    ax_tau.set_xlabel("t [s]")
    ax_tau.set_title(r"path parameter $\tau(t)$ (eq. 19)", fontsize=10)
    ax_tau.legend(fontsize=8, loc="lower right" if traj.tau[-1] > T else "upper left")
    ax_tau.grid(alpha=0.3)
    V, d = np.asarray(traj.V, float), np.asarray(traj.d, float)
    floor = 1e-12
    ax_v.semilogy(traj.t, np.maximum(V, floor), color="tab:purple", lw=1.2, label="$V_{z_e}(x)$")
    ax_v.semilogy(traj.t, np.maximum(d, floor), color=LEVEL_SET, lw=1.2, ls="--", label="safe level $d$")
    ax_v.set_xlabel("t [s]")
    ax_v.set_title(r"safe tube: $V \leq d$", fontsize=10)
    ax_v.legend(fontsize=8)
    ax_v.grid(alpha=0.3, which="both")


def plot_comparison(runs, path: str | None = None, *, labels=None, title: str | None = None, dpi: int = 130):
    """Several runs on one scene, side by side, with their clearances over time.

    Parameters
    ----------
    runs : sequence of (traj, controller)
        ``traj`` needs ``t``, ``z`` and ``clearance`` (a :class:`Trajectory`
        or any object with those arrays, e.g. an unfiltered run you
        integrated yourself); ``controller`` needs ``path`` and ``obstacles``
        (and ``certificate`` to draw level sets; pass ``traj`` with ``V``,
        ``d`` and ``tau`` for that).
    path : str, optional
        Write the figure there.
    labels : sequence of str, optional
        One title per run.
    title : str, optional
        Figure title.
    dpi : int
        Resolution of the written file.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _pyplot()
    runs = list(runs)
    if not runs:
        raise InvalidArgumentError("runs must hold at least one (traj, controller) pair")
    labels = [f"run {k + 1}" for k in range(len(runs))] if labels is None else list(labels)
    if len(labels) != len(runs):
        raise InvalidArgumentError(
            f"labels must have one entry per run: got {len(labels)} for {len(runs)} runs"
        )
    zs = np.vstack([np.asarray(tr.z)[:, :2] for tr, _ in runs])
    lo, hi = _bounds(runs[0][1].path, runs[0][1].obstacles, zs)
    k = len(runs)
    width = 5.6 * k
    span = hi - lo
    top = min(max(5.6 * span[1] / span[0], 2.2), 5.0) + 0.9
    fig = plt.figure(figsize=(width, top + 3.6), layout="constrained")
    grid = fig.add_gridspec(2, k, height_ratios=[top + 0.8, 2.8])
    ax_c = fig.add_subplot(grid[1, :])
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, ((tr, ctrl), lab) in enumerate(zip(runs, labels, strict=True)):
        ax = fig.add_subplot(grid[0, j])
        plot_scene(ax, ctrl.path, ctrl.obstacles, bounds=(lo, hi))
        if all(hasattr(tr, a) for a in ("V", "d", "tau", "x")) and hasattr(ctrl, "certificate"):
            try:
                plot_level_sets(ax, tr, ctrl, level_set_times(tr, 4), resolution=200)
            except MininavError:  # pragma: no cover - a certificate without eta
                pass
        color = colors[j % len(colors)]
        ax.plot(tr.z[:, 0], tr.z[:, 1], color=color, lw=1.6, zorder=5, label="trajectory $z(t)$")
        ax.plot(*tr.z[0, :2], "o", color=color, ms=5, zorder=5)
        _collisions(ax, tr.z, tr.clearance)
        cmin = float(np.min(tr.clearance))
        ax.set_title(
            f"{lab}\nmin clearance {cmin:+.3f} m ({'collides' if cmin < 0 else 'safe'})", fontsize=10
        )
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.24), ncol=3, fontsize=8)
        ax_c.plot(tr.t, tr.clearance, color=color, lw=1.3, label=lab)
    ax_c.axhline(0.0, color="black", lw=1)
    ax_c.set_xlabel("t [s]")
    ax_c.set_ylabel("clearance [m]")
    ax_c.set_title("signed distance from $z(t)$ to the obstacles (below 0: collision)", fontsize=10)
    ax_c.legend(fontsize=8)
    ax_c.grid(alpha=0.3)
    if title is not None:
        fig.suptitle(title, fontsize=11)
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig


#: Panels of :func:`plot_crowd_frames` by default, how far ahead its arrows look [s], and how near the
#: goal the robot is when its default instants stop (a second later) [m].
_CROWD_FRAMES, _ARROW_AHEAD, _NEAR_GOAL = 8, 1.0, 0.25


def crowd_frame_times(traj, times=None) -> np.ndarray:
    """The instants [s] :func:`plot_crowd_frames` draws: ``times`` checked, or its default.

    The default is 8 instants evenly spaced from the start to one second after the robot came
    within 0.25 m of the goal to stay (the end of the run if it never did), stretched to include
    the closest approach (the sample of least clearance), one of them moved onto it.  An integer
    ``n`` asks for ``n`` such instants.

    Raises
    ------
    InvalidArgumentError
        ``times`` is neither None, an integer >= 1 nor a non-empty 1-D sequence of finite times
        within the run.
    """
    t = np.asarray(traj.t, dtype=float)
    t0, t1 = float(t[0]), float(t[-1])
    if times is None or (isinstance(times, (int, np.integer)) and not isinstance(times, bool)):
        n = _CROWD_FRAMES if times is None else int(times)
        if n < 1:
            raise InvalidArgumentError(f"times must be an integer >= 1 (a number of panels), got {times!r}")
        arrival = traj.time_to_goal(_NEAR_GOAL) if hasattr(traj, "time_to_goal") else float("nan")
        end = min(arrival + 1.0, t1) if math.isfinite(arrival) else t1
        clearance = np.asarray(getattr(traj, "clearance", ()), dtype=float)
        closest = float(t[int(np.argmin(clearance))]) if len(clearance) == len(t) else None
        if closest is not None:
            end = max(end, min(closest + 0.5, t1))
        grid = np.linspace(t0, end, n)
        if closest is not None and n > 1:
            grid[int(np.argmin(np.abs(grid - closest)))] = closest
        return np.unique(grid)
    try:
        out = np.asarray(times, dtype=float)
    except (TypeError, ValueError):
        out = np.zeros((0, 0))
    tol = 1e-9 * max(1.0, abs(t1))
    if (
        isinstance(times, bool)
        or out.ndim != 1
        or out.size == 0
        or not np.all(np.isfinite(out))
        or np.any(out < t0 - tol)
        or np.any(out > t1 + tol)
    ):
        raise InvalidArgumentError(
            f"times must be None, an integer >= 1, or a non-empty 1-D sequence of finite times [s] "
            f"within the run [{t0:g}, {t1:g}], got {times!r}"
        )
    return out


def plot_crowd_frames(
    scene,
    traj,
    times=None,
    *,
    ncols: int = 4,
    axes=None,
    path: str | None = None,
    title: str | None = None,
    dpi: int = 130,
):
    """A strip of frames of one run among people that move: one small panel per instant.

    Each panel shows the path (red) and its endpoint, the static obstacles (black), the people as
    discs where they are at that instant (orange; red when in contact with the robot), each with an
    arrow to where it will be one second later (:meth:`MovingCircles.centers_at`), and the robot as
    a blue dot at its output ``z(t)`` with its trail so far.  The people's discs already hold the
    robot's radius (``person_radius + robot_radius``, :func:`mininav.scenarios.crowd`), so the robot
    is a point: a contact is the dot inside a disc (signed distance ``|z - c_i| - r_i < 0``), and
    a dot on a disc's edge is the two bodies touching.  Each panel's title gives ``t`` and the
    robot's speed ``|z'(t)|`` (finite differences of the output samples).

    Parameters
    ----------
    scene : CrowdScenario
        From :func:`mininav.scenarios.crowd`: its ``path``, ``people`` (a :class:`MovingCircles`,
        or None), ``static`` (Circles or None) and ``name`` are drawn.  Any object with a planar
        ``path`` and those of the others it has will do.
    traj : Trajectory
        The run on ``scene`` (:func:`mininav.simulate`).
    times : None, int or sequence of float, optional
        The instants [s], each drawn at the output sample nearest to it.  None: 8 instants evenly
        spaced from the start to one second after the robot came within 0.25 m of the goal to
        stay, one of them the closest approach (see :func:`crowd_frame_times`); an integer ``n``:
        ``n`` such instants.
    ncols : int
        Panels per row of the strip.
    axes : sequence of matplotlib Axes, optional
        Draw into these (one per instant) instead of a new figure; no legend or title is added.
    path : str or path-like, optional
        Write the figure there.
    title : str, optional
        Figure title; default: the scene's name, its number of people and the run's smallest
        clearance.
    dpi : int
        Resolution of the written file.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    InvalidArgumentError
        A bad ``times``, ``ncols`` or ``axes``, a ``scene`` without a path, an empty ``traj``, or
        a scene that is not planar.
    ExtraNotInstalledError
        matplotlib is not installed.
    """
    plt = _pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch

    from .geometry import Circles

    if not hasattr(scene, "path"):
        raise InvalidArgumentError(
            "scene must be a CrowdScenario (mininav.scenarios.crowd) or have a path, "
            f"got {type(scene).__name__}"
        )
    if not hasattr(traj, "z") or len(traj.t) == 0:
        raise InvalidArgumentError("traj must be a non-empty Trajectory from mininav.simulate")
    if isinstance(ncols, bool) or not isinstance(ncols, (int, np.integer)) or ncols < 1:
        raise InvalidArgumentError(f"ncols must be an integer >= 1, got {ncols!r}")
    people = getattr(scene, "people", None)
    static = getattr(scene, "static", None)
    still = static if static is not None else Circles(np.zeros((0, 2)), np.zeros(0))
    _check_planar(still, scene.path)
    if people is not None and people.dim != 2:
        raise InvalidArgumentError(f"the people must move in the plane (p = 2), got p = {people.dim}")
    instants = crowd_frame_times(traj, times)
    t = np.asarray(traj.t, dtype=float)
    z = np.asarray(traj.z, dtype=float)[:, :2]
    j = np.searchsorted(t, instants).clip(1, max(1, len(t) - 1))
    if len(t) > 1:
        idx = np.where(np.abs(t[j - 1] - instants) <= np.abs(t[j] - instants), j - 1, j)
        speed = np.linalg.norm(np.gradient(z, t, axis=0), axis=1)
    else:
        idx, speed = np.zeros(len(instants), dtype=int), np.zeros(1)
    n = len(instants)
    if axes is None:
        lo, hi = _bounds(scene.path, still, z, margin=1.0)
        # widen the short side to 60 % of the long one: people come from the side of a straight path
        widen = np.maximum(0.6 * np.max(hi - lo) - (hi - lo), 0.0) / 2.0
        lo, hi = lo - widen, hi + widen
        span = hi - lo
        cols = min(int(ncols), n)
        rows = math.ceil(n / cols)
        side = 3.0
        height = min(max(side * span[1] / span[0], 1.6), 4.5)
        fig, grid = plt.subplots(
            rows, cols, figsize=(side * cols, height * rows + 1.1), squeeze=False, layout="constrained"
        )
        panels = list(grid.ravel())
        for ax in panels[n:]:
            ax.set_visible(False)
        panels = panels[:n]
    else:
        panels = list(axes)
        if len(panels) != n:
            raise InvalidArgumentError(
                f"axes must hold one Axes per instant: got {len(panels)} for {n} instants"
            )
        fig = panels[0].figure
        lo = hi = None
    radii = np.zeros(0) if people is None else np.asarray(people.radii, dtype=float)
    for ax, k in zip(panels, idx, strict=True):
        tk = float(t[k])
        plot_scene(ax, scene.path, still, label=False, bounds=None if lo is None else (lo, hi))
        contact = False
        if people is not None and len(radii) > 0:
            centers = np.asarray(people.centers_at(tk), dtype=float)
            ahead = np.asarray(people.centers_at(tk + _ARROW_AHEAD), dtype=float) - centers
            touching = np.linalg.norm(centers - z[k], axis=1) - radii < 0.0
            contact = bool(np.any(touching))
            for c, r, hit in zip(centers, radii, touching, strict=True):
                color = CONTACT if hit else PERSON
                ax.add_patch(
                    Circle(tuple(c), r, facecolor=color, edgecolor=color, alpha=0.5, lw=0.8, zorder=3.5)
                )
            ax.quiver(
                centers[:, 0],
                centers[:, 1],
                ahead[:, 0],
                ahead[:, 1],
                angles="xy",
                scale_units="xy",
                scale=1.0,
                width=0.008,
                color="0.25",
                zorder=3.6,
            )
        ax.plot(z[: k + 1, 0], z[: k + 1, 1], color=TRAJECTORY, lw=1.6, zorder=5)
        ax.plot(*z[k], "o", color=TRAJECTORY, mec="white", mew=0.6, ms=5.5, zorder=6)
        ax.set_title(
            f"t = {tk:.1f} s, |z'| = {speed[k]:.2f} m/s" + (" (contact)" if contact else ""),
            fontsize=9,
            color=CONTACT if contact else "black",
        )
        ax.tick_params(labelsize=7)
        ax.set_xlabel("")
        ax.set_ylabel("")
    if axes is None:
        handles = [
            Line2D([], [], color=PATH, lw=1.6, label="path"),
            Patch(facecolor=PERSON, alpha=0.5, label="person (radius + robot's)"),
            Patch(facecolor=CONTACT, alpha=0.5, label="person in contact"),
            Line2D([], [], color="0.25", lw=1.2, label=f"arrow: where it is {_ARROW_AHEAD:g} s later"),
            Line2D([], [], color=TRAJECTORY, marker="o", lw=1.2, label="robot z(t) and its trail"),
        ]
        if static is not None and len(static):
            handles.insert(1, Patch(facecolor=OBSTACLE, label="static obstacles"))
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
        if title is None:
            count = 0 if people is None else len(people)
            name = getattr(scene, "name", "crowd")
            cmin = float(getattr(traj, "min_clearance", np.min(traj.clearance)))
            title = f"{name}: {count} people, min clearance {cmin:+.3f} m"
        fig.suptitle(title, fontsize=11)
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig
