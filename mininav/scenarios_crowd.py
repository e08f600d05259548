"""Crowds: pedestrians on straight tracks crossing a robot's corridor (:func:`mininav.scenarios.crowd`).

A scene is a straight path of ``length`` metres from the origin in a seeded random direction, and
``n_people`` pedestrians, each a disc of ``person_radius`` with the robot's own ``robot_radius``
folded in (0.3 + 0.2 = 0.5 m by default), walking at a constant velocity that carries it across
the path.  Each person crosses the path at a seeded point and time (within the first
``length / 0.8`` seconds, when the robot is near), at an angle of 30 to 150 degrees to it and a
speed between half of ``speed`` and ``speed``; its declared bound ``max_speed`` is its true speed,
so the controller's assumption holds.  At ``t = 0`` every disc is at least 1 m from the start and
the goal (its edge, not its centre); after that a person may walk anywhere, the goal included
(a contact with a robot at rest is the person's doing: passive safety, Concepts).

``liar=i`` is the negative control: person ``i`` walks :data:`LIAR_FACTOR` times faster than its
declared bound (through the same crossing point at the same time); the controller's sensor must
notice it, warn and fail the run.
"""

from __future__ import annotations

import math

import numpy as np

from ._validation import positive
from .errors import InvalidArgumentError
from .geometry import Circles, MovingCircles, Path
from .model.systems import ControlAffineSystem, DoubleIntegrator, Unicycle
from .scenarios_social import social_tracks

__all__ = ["crowd_task", "crowd_controller", "CrowdTracks", "LIAR_FACTOR", "CROWD_SYSTEMS", "START_CLEARANCE"]

#: How many times faster than its declared bound the liar of :func:`crowd_task` walks.
LIAR_FACTOR = 2.0
#: The systems a crowd scene drives, with their input bounds.
CROWD_SYSTEMS = {"unicycle": ([-2.0, -4.0], [2.0, 4.0]), "double_integrator": ([-5.0, -5.0], [5.0, 5.0])}
#: Every person's disc keeps this far from the start and the goal at t = 0 [m] (edge to point).
START_CLEARANCE = 1.0
#: The recommended controller: the hold [s], the governor gains and the unicycle pursuit's lookahead [m].
_DT, _GAIN, _LOOKAHEAD = 0.1, {"unicycle": 1000.0, "double_integrator": 10.0}, 0.6
#: A static circle keeps this far from the path (its edge) [m].
_STATIC_CLEARANCE = 0.6
_ATTEMPTS = 1000


class CrowdTracks:
    """``t -> (k, 2)``: straight tracks ``p_i + v_i t`` (a picklable callable for :class:`MovingCircles`)."""

    def __init__(self, start: np.ndarray, velocity: np.ndarray) -> None:
        self.start = np.array(start, dtype=float)
        self.velocity = np.array(velocity, dtype=float)
        self.start.setflags(write=False)
        self.velocity.setflags(write=False)

    def __call__(self, t) -> np.ndarray:
        return self.start + self.velocity * float(t)


def _pick(rng: np.random.Generator, v) -> int:
    return int(rng.integers(v[0], v[1] + 1)) if isinstance(v, tuple) else int(v)


def crowd_task(
    seed: int,
    n_people: int | tuple[int, int] = 10,
    system: str = "unicycle",
    speed: float = 1.0,
    *,
    length: float = 10.0,
    n_static: int = 0,
    person_radius: float = 0.3,
    robot_radius: float = 0.2,
    t_final: float = 60.0,
    liar: int | None = None,
    model: str = "straight",
) -> dict:
    """The fields of a crowd scene, for :func:`mininav.scenarios.crowd` (see the module).

    Parameters
    ----------
    seed : int
        Everything random comes from ``numpy.random.default_rng(seed)``.
    n_people : int or (lo, hi)
        Pedestrians (>= 0); a pair draws the count from ``lo..hi`` (inclusive) with the seed.
    system : {"unicycle", "double_integrator"}
        The kinematic unicycle (``x0 = [0, 0, heading]``, ``|v| <= 2 m/s``, ``|w| <= 4 rad/s``) or
        the planar double integrator (``x0`` at rest, ``|u_i| <= 5 m/s^2``).
    speed : float
        The people's top speed [m/s] (> 0): each walks at a seeded speed in ``[speed / 2, speed]``.
    length : float
        The path's length [m] (>= 4).
    n_static : int
        Static circles (radius 0.2-0.5 m, inflated by ``robot_radius`` too) beside the path, each at
        least 0.6 m from it.
    person_radius, robot_radius : float
        [m]; the people's discs have radius ``person_radius + robot_radius``.
    t_final : float
        The horizon [s].
    liar : int, optional
        The negative control: person ``liar`` walks :data:`LIAR_FACTOR` times faster than its
        declared bound (``model="straight"`` only).
    model : {"straight", "social"}
        ``"straight"``: constant velocities.  ``"social"``: each person starts where the straight
        track starts and walks the same way at the same desired speed, but avoids the others and
        the static circles under the social force model
        (:func:`mininav.scenarios_social.social_tracks`); its declared bound is its track's
        (``MovingCircles.from_samples``), at most its desired speed.
    """
    if model not in ("straight", "social"):
        raise InvalidArgumentError(f"model must be 'straight' or 'social', got {model!r}")
    if model == "social" and liar is not None:
        raise InvalidArgumentError("liar= needs model='straight' (a social track declares its own bound)")
    if system not in CROWD_SYSTEMS:
        raise InvalidArgumentError(
            f"system must be one of {', '.join(map(repr, CROWD_SYSTEMS))}, got {system!r}"
        )
    vmax = positive("speed", speed)
    L = positive("length", length)
    if L < 4.0:
        raise InvalidArgumentError(f"length must be at least 4 m (room for the crossings), got {length!r}")
    rp, rr = positive("person_radius", person_radius), positive("robot_radius", robot_radius, allow_zero=True)
    tf = positive("t_final", t_final)
    if isinstance(n_static, bool) or not isinstance(n_static, (int, np.integer)) or n_static < 0:
        raise InvalidArgumentError(f"n_static must be an integer >= 0, got {n_static!r}")
    if isinstance(n_people, tuple):
        if len(n_people) != 2 or not 0 <= n_people[0] <= n_people[1]:
            raise InvalidArgumentError(
                f"n_people must be an integer >= 0 or a pair lo <= hi, got {n_people!r}"
            )
    elif isinstance(n_people, bool) or not isinstance(n_people, (int, np.integer)) or n_people < 0:
        raise InvalidArgumentError(f"n_people must be an integer >= 0 or a pair lo <= hi, got {n_people!r}")
    rng = np.random.default_rng(seed)
    k = _pick(rng, n_people)
    if liar is not None and (
        isinstance(liar, bool) or not isinstance(liar, (int, np.integer)) or not 0 <= liar < k
    ):
        raise InvalidArgumentError(f"liar must be None or a person's index in 0..{k - 1}, got {liar!r}")
    heading = float(rng.uniform(-math.pi, math.pi))
    e = np.array([math.cos(heading), math.sin(heading)])
    normal = np.array([-e[1], e[0]])
    start, goal = np.zeros(2), L * e
    radius = rp + rr
    keep = START_CLEARANCE + radius
    crossing_window = L / 0.8
    p0: list[np.ndarray] = []
    vel: list[np.ndarray] = []
    v_abs: list[float] = []
    for _ in range(k):
        for _ in range(_ATTEMPTS):
            s_c = rng.uniform(1.0, L - 1.0)
            t_c = rng.uniform(0.0, crossing_window)
            ang = math.radians(rng.uniform(30.0, 150.0)) * (1.0 if rng.random() < 0.5 else -1.0)
            v = rng.uniform(0.5 * vmax, vmax)
            direction = math.cos(ang) * e + math.sin(ang) * normal
            cross = start + s_c * e
            # the truthful start and the liar's (it passes the same point at the same time, faster):
            # both keep clear of the start and the goal, so the scene does not depend on ``liar``
            at0 = [cross - f * v * t_c * direction for f in (1.0, LIAR_FACTOR)]
            if all(np.linalg.norm(q - start) >= keep and np.linalg.norm(q - goal) >= keep for q in at0):
                break
        else:  # pragma: no cover - the window is wide: a crossing far from both ends always exists
            raise InvalidArgumentError(f"crowd(seed={seed}): no start for person {len(p0)} was found")
        f = LIAR_FACTOR if liar == len(p0) else 1.0
        p0.append(cross - f * v * t_c * direction)
        vel.append(f * v * direction)
        v_abs.append(v)
    starts = np.array(p0).reshape(k, 2)
    people = MovingCircles(CrowdTracks(starts, np.array(vel).reshape(k, 2)), radius, np.array(v_abs))
    path = Path.polyline(np.array([start, goal]))
    static = None
    if n_static:
        centers: list[np.ndarray] = []
        radii: list[float] = []
        for _ in range(_ATTEMPTS * n_static):
            if len(centers) == n_static:
                break
            r = rng.uniform(0.2, 0.5)
            c = (
                start
                + rng.uniform(0.0, L) * e
                + rng.choice([-1.0, 1.0])
                * rng.uniform(_STATIC_CLEARANCE + r + rr, _STATIC_CLEARANCE + r + rr + 1.5)
                * normal
            )
            if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) < r + rr + START_CLEARANCE:
                continue
            if centers and np.min(np.linalg.norm(np.array(centers) - c, axis=1) - np.array(radii)) < r:
                continue
            centers.append(c)
            radii.append(r)
        static = Circles(np.array(centers).reshape(-1, 2), np.array(radii) + rr)
        if len(static) and float(static.path_clearance(path).clearance) < _STATIC_CLEARANCE - 1e-9:
            raise AssertionError("a static circle is too close to the path")  # pragma: no cover
    if model == "social":  # the same starts and directions, each avoiding the others and the circles
        far = starts + np.array(vel).reshape(k, 2) * (tf + 10.0)  # a goal beyond the horizon: walk through
        still = None
        if static is not None and len(static):
            still = (static.centers, static.radii - rr)  # the circles' own radii (the robot's is folded in)
        times, tracks = social_tracks(starts, far, np.array(v_abs), rp, tf, static=still)
        people = MovingCircles.from_samples(times, tracks, radius)
    sys_: ControlAffineSystem
    if system == "unicycle":
        sys_, x0 = Unicycle(), np.array([0.0, 0.0, heading])
    else:
        sys_, x0 = DoubleIntegrator(), np.zeros(4)
    obstacles = people if static is None else static | people
    name = (
        f"crowd-{system}-{seed}"
        + ("" if liar is None else f"-liar{liar}")
        + ("-social" if model == "social" else "")
    )
    return dict(
        name=name,
        system=sys_,
        path=path,
        obstacles=obstacles,
        x0=x0,
        t_final=tf,
        goal=goal,
        people=people,
        static=static,
        robot_radius=rr,
        person_radius=rp,
        speed=vmax,
        liar=liar,
        seed=int(seed),
        bounds=CROWD_SYSTEMS[system],
        system_name=system,
        model=model,
    )


def crowd_controller(scene, **kwargs):
    """The recommended controller for a crowd scene (keyword arguments override).

    A :class:`~mininav.PathFollowingController` on the scene's path and obstacles (the people's
    discs already hold the robot's radius) with the closed-form filter, the scene's bounds and a
    10 Hz hold (``dt = 0.1`` s).  The unicycle: governor gain ``c = 1000`` (the discrete governor's
    step is ``h c`` times its margin: near a person the tube is thin, and at ``c = 100`` the reference
    crawled; on seeds 0-39 the median time with people fell from 12.1 s to 9.4 s) and the nominal
    :class:`~mininav.PurePursuit` (lookahead 0.6 m, ``|v| <= 2``, ``|w| <= 4``; the Crowds tutorial
    measures it against :class:`~mininav.PathNominal`); the double integrator: ``c = 10`` and the
    controller's default nominal, ``|u_i| <= 5``.
    """
    from .core.path_nominal import PurePursuit

    defaults = dict(c=_GAIN[scene.system_name], solver="closed-form", bounds=scene.bounds, dt=_DT)
    if scene.system_name == "unicycle" and "nominal" not in kwargs:
        box = scene.bounds if kwargs.get("bounds") is None else kwargs["bounds"]
        defaults["nominal"] = PurePursuit.from_bounds(scene.system, scene.path, box, lookahead=_LOOKAHEAD)
    return scene.build_controller(scene.obstacles, defaults, **kwargs)
