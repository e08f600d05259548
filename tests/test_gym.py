"""Gymnasium integration: the shield around an environment that knows nothing of mininav."""

import numpy as np
import pytest

import mininav as mn

gym = pytest.importorskip("gymnasium")
from gymnasium import spaces  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

from mininav.gym import PathFollowingEnv, SafetyFilterWrapper, VectorSafetyFilterWrapper  # noqa: E402

CENTERS = np.array(
    [
        [1, 0],
        [2, 1],
        [3, 0],
        [4, 1],
        [1, 1.5],
        [2, -0.5],
        [3, 1.5],
        [4, -0.5],
        [0, 1],
        [5, 0],
        [6, 1],
        [-1, -0.2],
    ]
    + [[5.6, 1.9]],
    dtype=float,
)
RADII = np.array([0.3] * 4 + [0.2] * 4 + [0.3] * 4 + [0.25])
START, GOAL = np.array([-0.25, 0.25]), np.array([5.0, 1.0])
DT = 0.05


class PointMassEnv(gym.Env):
    """A point mass among circles, its acceleration held for 1/20 s; clearance checked 10 times a sample.

    Written here, with numpy alone: it knows nothing of mininav.
    """

    metadata = {"render_modes": []}

    def __init__(self, max_steps=1200):
        self.action_space = spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)
        self.max_steps = max_steps

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = np.r_[START, 0.0, 0.0]
        self.k = 0
        return self.x.copy(), {"source": "point-mass"}

    def clearance(self, p):
        return float(np.min(np.linalg.norm(CENTERS - p, axis=1) - RADII))

    def step(self, action):
        a = np.asarray(action, dtype=float)
        h = DT / 10
        worst = np.inf
        for _ in range(10):  # exact ZOH of the double integrator, sampled between samples
            self.x = np.r_[self.x[:2] + h * self.x[2:] + 0.5 * h * h * a, self.x[2:] + h * a]
            worst = min(worst, self.clearance(self.x[:2]))
        self.k += 1
        collided = worst < 0.0
        return self.x.copy(), 0.0, collided, self.k >= self.max_steps, {"clearance": worst}


def pd(obs):
    return -4 * (obs[:2] - GOAL) - 4 * obs[2:]


@pytest.fixture(scope="module")
def ctrl():
    sc = mn.scenarios.paper("double_integrator")
    return mn.PathFollowingController(sc.system, sc.path, mn.Circles(CENTERS, RADII))


def run(env, policy, steps):
    obs, _ = env.reset(seed=0)
    worst, infos = np.inf, []
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(policy(obs))
        worst = min(worst, info["clearance"])
        infos.append(info)
        if term or trunc:
            break
    return obs, worst, infos


def test_the_naive_policy_collides_unshielded():
    _, worst, _ = run(PointMassEnv(), pd, 1200)
    assert worst < 0.0


def test_shielded_it_never_collides_and_reaches_the_goal(ctrl):
    env = SafetyFilterWrapper(PointMassEnv(), ctrl, dt=DT)
    obs, worst, infos = run(env, pd, 1200)
    assert worst > 0.0
    assert np.linalg.norm(obs[:2] - GOAL) < 0.1
    last = infos[-1]
    assert "clearance" in last  # the inner info, no key removed
    mn_info = last["mininav"]
    keys = {"u_nom", "u_safe", "intervened", "correction", "V", "d", "margin", "tau", "status", "fallback"}
    assert keys <= set(mn_info)
    assert mn_info["margin"] == pytest.approx(mn_info["d"] - mn_info["V"])
    episode = mn_info["episode"]  # the step that ends the episode (truncated at 1200)
    assert episode["steps"] == 1200 and episode["interventions"] > 0 and episode["fallbacks"] == 0
    assert all("episode" not in i["mininav"] for i in infos[:-1])
    assert sum(i["mininav"]["intervened"] for i in infos) == episode["interventions"]
    assert all(i["cost"] in (0.0, 1.0) for i in infos)


def test_the_action_is_cast_and_reset_resets_the_governor(ctrl):
    inner = PointMassEnv()
    seen = []
    original = inner.step

    def spy(action):
        seen.append(action)
        return original(action)

    inner.step = spy
    env = SafetyFilterWrapper(inner, ctrl, dt=DT)
    obs, _ = env.reset()
    for _ in range(20):
        obs, *_ = env.step(pd(obs))
    assert seen[-1].dtype == np.float32
    assert env.tau > 0.0
    env.reset()
    assert env.tau == 0.0


def test_bounds_come_from_the_action_space_and_must_agree(ctrl):
    inner = PointMassEnv()
    inner.action_space = spaces.Box(-20.0, 20.0, shape=(2,), dtype=np.float32)
    env = SafetyFilterWrapper(inner, ctrl, dt=DT)
    np.testing.assert_array_equal(env.controller.filter.lb, [-20, -20])
    sc = mn.scenarios.paper("double_integrator")
    bounded = mn.PathFollowingController(
        sc.system, sc.path, mn.Circles(CENTERS, RADII), bounds=([-30] * 2, [30] * 2)
    )
    with pytest.raises(mn.InvalidArgumentError, match="ctrl has bounds"):
        SafetyFilterWrapper(inner, bounded, dt=DT)


def test_bad_arguments_name_themselves(ctrl):
    sc = mn.scenarios.paper("double_integrator")
    explicit = mn.PathFollowingController(sc.system, sc.path, mn.Circles(CENTERS, RADII), solver=None)
    with pytest.raises(mn.InvalidArgumentError, match="ctrl needs a QP"):
        SafetyFilterWrapper(PointMassEnv(), explicit, dt=DT)
    with pytest.raises(mn.InvalidArgumentError, match="dt = 0.05 s, but the controller was designed for"):
        SafetyFilterWrapper(PointMassEnv(), ctrl.for_period(0.1), dt=DT)
    with pytest.raises(mn.InvalidArgumentError, match="dt must be a positive"):
        SafetyFilterWrapper(PointMassEnv(), ctrl, dt=0)
    env = SafetyFilterWrapper(PointMassEnv(), ctrl, dt=DT)
    with pytest.raises(mn.InvalidArgumentError, match="call reset"):
        env.step(np.zeros(2))
    env.reset()
    with pytest.raises(mn.InvalidArgumentError, match="action must be finite"):
        env.step(np.array([np.nan, 0.0]))


def test_vector_shield_never_collides_and_masks_autoreset(ctrl):
    venv = gym.vector.SyncVectorEnv(
        [lambda: PointMassEnv(max_steps=1200), lambda: PointMassEnv(max_steps=300)]
    )
    env = VectorSafetyFilterWrapper(venv, ctrl, dt=DT)
    obs, _ = env.reset(seed=0)
    worst = np.full(2, np.inf)
    resets = 0
    for _ in range(1200):
        last = obs
        obs, _, term, trunc, infos = env.step(np.array([pd(o) for o in obs]))
        info = infos["mininav"]
        live = ~info["reset"]
        worst[live] = np.minimum(worst[live], infos["clearance"][live])
        if info["reset"].any():
            resets += 1
            assert not info["intervened"][info["reset"]].any() and infos["cost"][info["reset"]].max() == 0
            assert info["tau"][info["reset"]].max() == 0.0
        assert not term.any()
    assert (worst > 0).all()
    assert resets == 3  # the short episodes end at steps 300, 601, 902
    assert np.linalg.norm(last[0][:2] - GOAL) < 0.1


def test_path_following_env_passes_check_env():
    import warnings

    env = gym.make("mininav/PathFollowing-v0")
    assert isinstance(env.unwrapped, PathFollowingEnv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        check_env(env.unwrapped)
        check_env(PathFollowingEnv(scene="random"))


class ScriptedEnv(PointMassEnv):
    """Replays recorded states whatever the action: the shields compared see the same states."""

    def __init__(self, script, max_steps):
        super().__init__(max_steps)
        self.script = script

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed)
        self.x = self.script[0].copy()
        return self.x.copy(), info

    def step(self, action):
        self.k += 1
        self.x = self.script[self.k].copy()
        return self.x.copy(), 0.0, False, self.k >= self.max_steps, {"clearance": self.clearance(self.x[:2])}


@pytest.fixture(scope="module")
def script(ctrl):
    """70 states of a noisy PD's shielded run: in and out of the tube, with and without interventions."""
    env = SafetyFilterWrapper(PointMassEnv(), ctrl, dt=DT)
    obs, _ = env.reset()
    rng = np.random.default_rng(1)
    states = [obs]
    for _ in range(70):
        obs, *_ = env.step(pd(obs) + rng.normal(0.0, 3.0, 2))
        states.append(obs)
    return np.array(states)


def _close(a, b, tol):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.all(np.abs(a - b) <= tol * np.maximum(1.0, np.abs(b))), (a, b)


@pytest.mark.parametrize("solver, tol", [("closed-form", 1e-12), ("osqp", 1e-8)])
def test_vector_shield_equals_the_per_env_loop(ctrl, script, solver, tol):
    """Each step, row by row: the batched step equals ctrl.step at that row's state, tau and action
    (relative 1e-12 for the exact closed form; OSQP, warm-started from another row, to its tolerance),
    and tau advances by Governor.advance; the bookkeeping (resets, episodes, costs) equals that of
    SafetyFilterWrapper on each sub-environment at the same states, across next-step autoresets."""
    ctrl = ctrl.replace(solver=solver)
    lengths = (12, 20, 30)
    venv = gym.vector.SyncVectorEnv([lambda k=k: ScriptedEnv(script, k) for k in lengths])
    vec = VectorSafetyFilterWrapper(venv, ctrl, dt=DT)
    held = vec.controller
    singles = [SafetyFilterWrapper(ScriptedEnv(script, k), ctrl, dt=DT) for k in lengths]
    obs, _ = vec.reset(seed=0)
    for single in singles:
        single.reset()
    rng = np.random.default_rng(3)
    ended = [False] * len(lengths)
    checked = resets = episodes = interventions = 0
    for _ in range(40):
        actions = np.array([pd(o) + rng.normal(0.0, 3.0, 2) for o in obs], dtype=np.float32)
        X, Tau = obs.copy(), vec.tau
        obs, _, term, trunc, infos = vec.step(actions)
        info = infos["mininav"]
        for i, single in enumerate(singles):
            if ended[i]:  # the vector env resets this row now; the single env is reset by hand
                assert info["reset"][i] and not info["intervened"][i] and infos["cost"][i] == 0.0
                assert info["tau"][i] == 0.0 == vec.tau[i] and info["status"][i] == "reset"
                own, _ = single.reset()
                np.testing.assert_array_equal(obs[i], own)
                ended[i] = False
                resets += 1
                continue
            assert not info["reset"][i]
            u, tau_dot, si = held.step(0.0, X[i], Tau[i], actions[i])  # the per-env loop's step
            _close(info["u_safe"][i], u, tol)
            _close([info["V"][i], info["d"][i], info["tau"][i]], [si.V, si.d, Tau[i]], tol)
            assert (info["status"][i], info["fallback"][i], info["code"][i]) == (
                si.status,
                si.fallback,
                si.code,
            )
            _close(vec.tau[i], held.governor.advance(float(Tau[i]), tau_dot, DT), tol)
            own, _, t_i, tr_i, inf = single.step(actions[i])
            np.testing.assert_array_equal(obs[i], own)  # the script
            one = inf["mininav"]
            for key in ("u_nom", "u_safe", "correction", "V", "d", "margin", "tau"):
                _close(info[key][i], one[key], 1e-8)  # tau's feedback amplifies rounding over the steps
            for key in ("intervened", "status", "fallback", "code"):
                assert info[key][i] == one[key], key
            assert infos["cost"][i] == inf["cost"]
            assert (t_i, tr_i) == (term[i], trunc[i])
            if t_i or tr_i:
                assert info["_episode"][i]
                episode = {k: info["episode"][k][i] for k in one["episode"]}
                assert episode == pytest.approx(one["episode"], rel=1e-8, abs=1e-8)
                ended[i] = True
                episodes += 1
            elif "_episode" in info:
                assert not info["_episode"][i]
            checked += 1
            interventions += one["intervened"]
    assert episodes == 5 and resets == 5  # ends at steps 12, 25, 38 (12 each), 20 and 30
    assert checked == 40 * 3 - resets
    assert interventions > 10  # the noisy policy needed the shield


def test_vector_shield_names_the_bad_sub_environment(ctrl):
    venv = gym.vector.SyncVectorEnv([PointMassEnv, PointMassEnv])
    vec = VectorSafetyFilterWrapper(venv, ctrl, dt=DT)
    with pytest.raises(mn.InvalidArgumentError, match="call reset"):
        vec.step(np.zeros((2, 2)))
    vec.reset()
    with pytest.raises(mn.InvalidArgumentError, match="sub-environment 1 must be finite"):
        vec.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))
    seen = []
    inner = venv.envs[0]
    original = inner.step
    inner.step = lambda a: seen.append(a) or original(a)
    vec.step(np.zeros((2, 2)))  # float64 actions reach the sub-environment in its action space's dtype
    assert seen[-1].dtype == np.float32


@pytest.mark.parametrize("scene", ["warehouse", "office", "map-file"])
def test_map_scenes_pass_check_env_and_the_shield_keeps_them_clear(scene, tmp_path):
    import warnings

    from mininav.geometry import worlds

    kwargs = {}
    if scene == "map-file":  # a ROS map_server map written to disk, read back by the env
        pytest.importorskip("yaml")
        pytest.importorskip("PIL")
        yaml_path = worlds.write_office(tmp_path)
        office = worlds.office()
        scene, kwargs = f"map:{yaml_path}", {"start": office.start, "goal": office.goal}
    env = gym.make("mininav/PathFollowing-v0", scene=scene, t_final=20.0, **kwargs)
    sc = env.unwrapped.scenario
    assert sc.path.length > 5.0 and float(sc.obstacles.distance(sc.path.endpoint)) >= 0.25
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        check_env(env.unwrapped)
    # a PD to the goal ignores the walls: it hits one; shielded (bounds from the action space) it keeps clear
    goal = sc.path.endpoint
    obs, _ = env.reset(seed=0)
    for _ in range(400):
        obs, _, term, _, info = env.step(-4.0 * (obs[:2] - goal) - 4.0 * obs[2:])
        if term:
            break
    assert info["clearance"] < 0.0
    ctrl = mn.PathFollowingController(sc.system, sc.path, sc.obstacles)
    shielded = SafetyFilterWrapper(env, ctrl, dt=env.unwrapped.dt)
    obs, _ = shielded.reset(seed=0)
    worst, start = np.inf, obs[:2].copy()
    for _ in range(400):
        obs, _, term, trunc, info = shielded.step(-4.0 * (obs[:2] - goal) - 4.0 * obs[2:])
        worst = min(worst, info["clearance"])
        if term or trunc:
            break
    assert worst > 0.0  # no collision, between samples too
    assert trunc or info["distance_to_goal"] < env.unwrapped.goal_tolerance  # it ended at the goal or at 20 s
    assert info["mininav"]["tau"] > 1.0 and np.linalg.norm(obs[:2] - start) > 1.0  # it moved along the path


def test_map_scene_arguments_are_checked():
    with pytest.raises(mn.InvalidArgumentError, match="give start= and goal="):
        PathFollowingEnv(scene="map:/nonexistent.yaml")
    with pytest.raises(mn.InvalidArgumentError, match="start= and goal= set the task of a map scene"):
        PathFollowingEnv(scene="paper", start=[0.0, 0.0])
    with pytest.raises(mn.InvalidArgumentError, match="scene must be"):
        PathFollowingEnv(scene="warehous")
    with pytest.raises(FileNotFoundError):
        PathFollowingEnv(scene="map:/nonexistent.yaml", start=[1.0, 1.0], goal=[2.0, 2.0])


def _float32_obs(env):
    """The same environment, its observations rounded to float32 (as many environments emit them)."""
    space = spaces.Box(-np.inf, np.inf, shape=env.observation_space.shape, dtype=np.float32)
    return gym.wrappers.TransformObservation(env, lambda o: o.astype(np.float32), space)


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_the_cost_is_not_charged_for_rounding(dtype):
    """A random policy, shielded, on the registered env: every returned state lies in the tube to the
    controller's tolerance (the sampled design's promise), so no step costs; before, a third of them
    cost 1.0 for V - d of 1e-9 d (float64) to 2e-6 d (float32 observations)."""
    env = gym.make("mininav/PathFollowing-v0")
    env = _float32_obs(env) if dtype == "float32" else env
    sc = env.unwrapped.scenario
    shielded = SafetyFilterWrapper(env, mn.PathFollowingController(sc.system, sc.path, sc.obstacles), dt=DT)
    obs, _ = shielded.reset(seed=0)
    rng = np.random.default_rng(0)
    infos = []
    for _ in range(400):
        obs, _, term, trunc, info = shielded.step(rng.uniform(-10.0, 10.0, 2))
        infos.append(info)
        if term or trunc:
            break
    assert len(infos) > 100 and min(i["clearance"] for i in infos) > 0.0
    assert sum(i["cost"] for i in infos) == 0.0
    assert min(i["mininav"]["clearance"] for i in infos) > 0.0
    assert info["mininav"]["episode"]["cost"] == 0.0 and info["mininav"]["episode"]["min_clearance"] > 0.0


def test_the_vector_cost_is_not_charged_for_rounding():
    def make():
        return _float32_obs(gym.make("mininav/PathFollowing-v0", t_final=3.0))

    venv = gym.vector.SyncVectorEnv([make, make])
    sc = venv.envs[0].unwrapped.scenario
    vec = VectorSafetyFilterWrapper(venv, mn.PathFollowingController(sc.system, sc.path, sc.obstacles), dt=DT)
    vec.reset(seed=0)
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(80):  # 60 steps an episode: one autoreset each
        _, _, _, _, infos = vec.step(rng.uniform(-10.0, 10.0, (2, 2)))
        assert (infos["cost"] == 0.0).all()
        assert (infos["mininav"]["clearance"] > 0.0).all()
        resets += infos["mininav"]["reset"].sum()
    assert resets == 2


def test_the_cost_charges_real_violations_and_clearance_is_the_returned_states(ctrl):
    """Scripted states: inside an obstacle, then outside the tube by far; each costs 1.0 (the tolerance
    forgives rounding, not these), and info["mininav"]["clearance"] is the distance of the returned
    position (PointMassEnv's own)."""
    start = np.r_[START, 0.0, 0.0]
    inside = np.r_[CENTERS[0], 0.0, 0.0]  # the centre of an obstacle
    far = np.r_[START, 3.0, -3.0]  # at the start, 3 m/s towards the obstacles: V far above d
    script = np.array([start, inside, far])
    single = SafetyFilterWrapper(ScriptedEnv(script, 2), ctrl, dt=DT)
    vec = VectorSafetyFilterWrapper(gym.vector.SyncVectorEnv([lambda: ScriptedEnv(script, 2)]), ctrl, dt=DT)
    single.reset()
    vec.reset(seed=0)
    for k in (1, 2):
        _, _, _, trunc, info = single.step(np.zeros(2))
        _, _, _, _, infos = vec.step(np.zeros((1, 2), dtype=np.float32))
        own = PointMassEnv().clearance(script[k][:2])
        assert info["cost"] == 1.0 == infos["cost"][0], k
        assert info["mininav"]["clearance"] == pytest.approx(own, rel=1e-12, abs=1e-12)
        assert infos["mininav"]["clearance"][0] == pytest.approx(own, rel=1e-12, abs=1e-12)
    V, d = single.controller.tube(far, single.tau)
    assert V > 2.0 * d  # the second state is outside the tube by far, not by rounding
    assert trunc and info["mininav"]["episode"]["min_clearance"] == pytest.approx(-RADII[0])
    assert infos["mininav"]["episode"]["min_clearance"][0] == pytest.approx(-RADII[0])


@pytest.mark.parametrize("value", [-1.0, 0.0, np.nan, np.inf])
@pytest.mark.parametrize("name", ["dt", "t_final", "a_max", "goal_tolerance"])
def test_path_following_env_refuses_a_bad_period_or_bound(name, value):
    with pytest.raises(mn.InvalidArgumentError, match=f"{name} must be a finite number > 0"):
        PathFollowingEnv(**{name: value})


def test_vector_shield_refuses_a_wrong_action_shape(ctrl):
    vec = VectorSafetyFilterWrapper(gym.vector.SyncVectorEnv([PointMassEnv, PointMassEnv]), ctrl, dt=DT)
    vec.reset(seed=0)
    for bad in (np.zeros((3, 2)), np.zeros((1, 2)), np.zeros((2, 3)), np.zeros(4)):
        with pytest.raises(mn.InvalidArgumentError, match=r"actions must have shape \(2, 2\)"):
            vec.step(bad)


def test_the_old_import_paths_give_the_package_modules_classes_and_register_once():
    """``mininav.gym`` and ``mininav.integrations.gym`` (once one module, now a package) name the same
    objects as the modules that define them, and importing every path registers the env exactly once."""
    import subprocess
    import sys

    import mininav.gym as short
    import mininav.integrations.gym as pkg
    from mininav.integrations.gym import env, shield, vector, wrappers

    names = [
        "MAP_SCENES",
        "PathFollowingEnv",
        "SafetyFilterWrapper",
        "VectorSafetyFilterWrapper",
        "map_scenario",
    ]
    assert sorted(short.__all__) == sorted(pkg.__all__) == names
    homes = {"SafetyFilterWrapper": wrappers, "VectorSafetyFilterWrapper": vector}
    for name in names:
        assert getattr(short, name) is getattr(pkg, name) is getattr(homes.get(name, env), name), name
    assert pkg.outside_tube is shield.outside_tube  # named in docs/pages/tutorials/stack.md
    assert gym.spec("mininav/PathFollowing-v0").entry_point == "mininav.integrations.gym:PathFollowingEnv"

    code = (
        "import warnings; warnings.simplefilter('error')\n"
        "import gymnasium as gym\n"
        "calls = []\n"
        "register = gym.register\n"
        "gym.register = lambda *a, **k: (calls.append(k.get('id', a[0] if a else None)), register(*a, **k))\n"
        "import mininav.gym, mininav.integrations.gym, mininav.integrations.gym.env\n"
        "from mininav.integrations.gym import wrappers, vector, shield\n"
        "from mininav.integrations.gym.env import PathFollowingEnv\n"
        "ids = sorted(k for k in gym.registry if k.startswith('mininav/'))\n"
        "made = type(gym.make('mininav/PathFollowing-v0').unwrapped)\n"
        "print(calls, ids, made is PathFollowingEnv)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["['mininav/PathFollowing-v0']", "['mininav/PathFollowing-v0']", "True"]
