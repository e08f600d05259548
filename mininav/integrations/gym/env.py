"""A Gymnasium environment to shield: :class:`PathFollowingEnv`, a double integrator among obstacles.

Importing this module (so also :mod:`mininav.gym` and :mod:`mininav.integrations.gym`) registers it
as ``"mininav/PathFollowing-v0"``, once.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..._validation import positive
from ...errors import InvalidArgumentError

__all__ = ["MAP_SCENES", "PathFollowingEnv", "map_scenario"]


#: The generated maps of :mod:`mininav.geometry.worlds` that ``PathFollowingEnv`` takes by name.
MAP_SCENES = ("warehouse", "office")


def map_scenario(scene: str, start=None, goal=None, clearance: float = 0.25, t_final: float = 60.0):
    """The double integrator's :class:`~mininav.scenarios.Scenario` on a map, along a planned path.

    ``scene`` is ``"warehouse"`` (:func:`mininav.geometry.worlds.warehouse`,
    polygons), ``"office"`` (:func:`mininav.geometry.worlds.office`, an
    occupancy grid) or ``"map:<file.yaml>"``, a ROS map_server map
    (:meth:`mininav.OccupancyGrid.from_ros`, unknown cells occupied).  The
    path is :func:`mininav.plan_path` from ``start`` to ``goal`` (the world's
    own by default; a map file needs both) keeping ``clearance``; the robot
    starts at rest at ``start``.
    """
    from ...geometry import Obstacles, OccupancyGrid, plan_path, worlds
    from ...model.systems import DoubleIntegrator
    from ...scenarios import Scenario

    obstacles: Obstacles
    if scene.startswith("map:"):
        yaml_path = scene[4:]
        if start is None or goal is None:
            raise InvalidArgumentError(
                f"scene {scene!r} is a map file: give start= and goal= (the map has no task of its own)"
            )
        obstacles, name = OccupancyGrid.from_ros(yaml_path), yaml_path
    else:
        world = worlds.warehouse() if scene == "warehouse" else worlds.office()
        obstacles, name = world.obstacles, world.name
        start = world.start if start is None else start
        goal = world.goal if goal is None else goal
    path = plan_path(obstacles, start, goal, clearance)
    x0 = np.r_[path.start, 0.0, 0.0]
    return Scenario(name, DoubleIntegrator(), path, obstacles, x0, float(t_final))


class PathFollowingEnv(gym.Env):
    """A double integrator among obstacles, held for ``dt`` seconds per action (exact ZOH).

    Observation: the state ``[p1, p2, v1, v2]`` (float64).  Action: the
    acceleration, float32 in ``[-a_max, a_max]^2``.  Reward: minus the
    distance to the goal times ``dt``; an episode terminates on a collision
    (checked between samples too) or at the goal (within ``goal_tolerance``),
    and is truncated after ``t_final`` seconds.

    Parameters
    ----------
    scene : str
        ``"paper"``: the paper's scene (eq. 21 path, 13 circles);
        ``"random"``: a seeded random one (:func:`mininav.scenarios.random_scene`,
        seeded by ``reset(seed=)``); ``"warehouse"`` or ``"office"``: a
        generated map (:mod:`mininav.geometry.worlds`) along a path planned
        by :func:`mininav.plan_path`; ``"map:<file.yaml>"``: a ROS map_server
        map file, with ``start`` and ``goal`` (see :func:`map_scenario`).
    dt : float
        Period [s].
    t_final : float
        Episode length [s].
    a_max : float
        Acceleration bound [m/s^2].
    goal_tolerance : float
        Distance to the goal that ends an episode [m].
    start, goal : array (2,), optional
        The task on a map scene (default: the world's own; required for a map file).
    clearance : float
        The clearance the planned path of a map scene keeps [m].
    render_mode : None
        No rendering.

    Attributes
    ----------
    scenario : Scenario
        The current scene: build the shield's controller from its system, path and obstacles.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scene="paper",
        dt=0.05,
        t_final=60.0,
        a_max=10.0,
        goal_tolerance=0.05,
        render_mode=None,
        *,
        start=None,
        goal=None,
        clearance=0.25,
    ):
        from ...scenarios import paper, random_scene

        is_map = isinstance(scene, str) and (scene in MAP_SCENES or scene.startswith("map:"))
        if not (is_map or scene in ("paper", "random")):
            raise InvalidArgumentError(
                f"scene must be 'paper', 'random', {', '.join(map(repr, MAP_SCENES))} or "
                f"'map:<file.yaml>', got {scene!r}"
            )
        if not is_map and (start is not None or goal is not None):
            raise InvalidArgumentError(
                f"start= and goal= set the task of a map scene; scene {scene!r} has its own"
            )
        if render_mode is not None:
            raise InvalidArgumentError(f"render_mode must be None (no rendering), got {render_mode!r}")
        self._paper, self._random = paper, random_scene
        self.scene = scene
        self.dt, self.t_final = positive("dt", dt), positive("t_final", t_final)
        self.goal_tolerance = positive("goal_tolerance", goal_tolerance)
        a = positive("a_max", a_max)
        self.render_mode = render_mode
        if is_map:
            self.scenario = map_scenario(scene, start, goal, clearance, t_final)
        else:
            self.scenario = paper("double_integrator")
        self.action_space = spaces.Box(-a, a, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)
        from scipy.linalg import expm

        A = np.zeros((4, 4))
        A[0, 2] = A[1, 3] = 1.0
        B = np.zeros((4, 2))
        B[2, 0] = B[3, 1] = 1.0
        self._sub = 5
        M = np.zeros((6, 6))
        M[:4, :4], M[:4, 4:] = A, B
        E = expm(M * self.dt / self._sub)
        self._Ad, self._Bd = E[:4, :4], E[:4, 4:]
        self._x = self.scenario.x0.copy()
        self._t = 0.0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if self.scene == "random":
            self.scenario = self._random(int(self.np_random.integers(2**31)), "double_integrator")
        self._x = np.asarray(self.scenario.x0, dtype=float).copy()
        self._t = 0.0
        return self._x.copy(), self._info()

    def _info(self):
        p = self._x[:2]
        return {
            "clearance": float(self.scenario.obstacles.distance(p)),
            "distance_to_goal": float(np.linalg.norm(p - self.scenario.path.endpoint)),
        }

    def step(self, action):
        u = np.clip(np.asarray(action, dtype=float).reshape(2), self.action_space.low, self.action_space.high)
        clearance = math.inf
        for _ in range(self._sub):
            self._x = self._Ad @ self._x + self._Bd @ u
            clearance = min(clearance, float(self.scenario.obstacles.distance(self._x[:2])))
        self._t += self.dt
        info = self._info()
        info["clearance"] = clearance
        collided = clearance < 0.0
        reached = info["distance_to_goal"] < self.goal_tolerance
        reward = -info["distance_to_goal"] * self.dt
        truncated = self._t >= self.t_final - 1e-9 and not (collided or reached)
        return self._x.copy(), float(reward), bool(collided or reached), bool(truncated), info


def _register() -> None:
    if "mininav/PathFollowing-v0" not in gym.registry:
        gym.register(id="mininav/PathFollowing-v0", entry_point="mininav.integrations.gym:PathFollowingEnv")


_register()
