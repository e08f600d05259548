"""``mininav bench --integrations``: what each integration costs per step on top of ``ctrl.step``.

On the paper's double integrator, at one state inside the tube where the
filter modifies a PD action (so the QP runs), in the same run and
interleaved block by block:

* **Gymnasium, single**: :meth:`SafetyFilterWrapper.step` over a trivial
  environment (it returns the same observation and an empty info) against
  ``ctrl.step(t, x, tau, nu)`` of the controller the wrapper runs (designed
  for ``dt``) at the same states and path parameters; the trivial
  environment's own step is timed apart.
* **Gymnasium, vector**: :meth:`VectorSafetyFilterWrapper.step` over a
  trivial vector environment of N copies, per sub-environment, against
  ``ctrl.step_batch`` of the same rows, per row.
* **python-control**: one call of the shield's output function
  (``shield.output(t, [tau], [x; nu])``, a new ``t`` each call so that its
  cache does not answer) against ``ctrl.step`` and ``ctrl.control``, for the
  continuous shield and the discrete one (``ctrl.dt`` set); and one
  right-hand side of ``closed`` against ``ctrl.control``.

Times are medians over blocks of 50 calls [us per step], and ``ratio`` is the
integration's time over the reference's in the same run; no test asserts them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ... import scenarios
from ..._progress import check_progress, progress_bar
from ...core.controller import PathFollowingController
from .report import write_json

__all__ = ["run", "format_rows", "main"]

DT = 0.05


def _median_us(fns: dict[str, Callable[[], Any]], blocks: int) -> dict[str, float]:
    """Median over ``blocks`` of each ``fn``'s time per call [us].

    ``fn()`` runs a block and returns its calls, or ``(seconds, calls)`` when it times
    itself (to leave a reset out).  The contenders run interleaved, block by block, so
    that the machine's load hits them alike.
    """
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(blocks):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            got = fn()
            elapsed = time.perf_counter() - t0
            if isinstance(got, tuple):
                elapsed, got = got
            times[k].append(elapsed / got * 1e6)
    return {k: float(np.median(v)) for k, v in times.items()}


def _scene():
    sc = scenarios.paper("double_integrator")
    goal = sc.path.endpoint
    x = np.r_[sc.path(0.5) + 0.02, 0.3, 0.0]
    nu = -4.0 * (x[:2] - goal) - 4.0 * x[2:]
    return sc, x, nu


def _gym_rows(sc, x, nu, calls: int, blocks: int, sizes) -> list[dict]:
    import gymnasium as gym
    from gymnasium import spaces

    from ...integrations.gym import SafetyFilterWrapper, VectorSafetyFilterWrapper

    class Constant(gym.Env):
        """Returns the same observation and an empty info at every step."""

        def __init__(self):
            self.observation_space = spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)
            self.action_space = spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return x.copy(), {}

        def step(self, action):
            return x.copy(), 0.0, False, False, {}

    ctrl = PathFollowingController(sc.system, sc.path, sc.obstacles)
    env = SafetyFilterWrapper(Constant(), ctrl, dt=DT)
    held = env.controller  # the controller designed for DT, which the wrapper runs
    env.reset()
    taus, statuses = [], set()
    for _ in range(calls):
        taus.append(env.tau)
        statuses.add(env.step(nu)[4]["mininav"]["status"])
    bare = Constant()

    def wrapper_block():
        env.reset()  # the same path parameters as ctrl.step's below; not timed
        t0 = time.perf_counter()
        for _ in range(calls):
            env.step(nu)
        return time.perf_counter() - t0, calls

    def step_block():
        for k, tau in enumerate(taus):
            held.step(k * DT, x, tau, nu)
        return calls

    def env_block():
        for _ in range(calls):
            bare.step(nu)
        return calls

    m = _median_us({"wrapper": wrapper_block, "ctrl.step": step_block, "env": env_block}, blocks)
    rows = [
        dict(
            integration="SafetyFilterWrapper.step",
            N=1,
            reference="ctrl.step (designed for dt)",
            integration_us=m["wrapper"],
            reference_us=m["ctrl.step"],
            env_us=m["env"],
            overhead_us=m["wrapper"] - m["ctrl.step"] - m["env"],
            status=",".join(sorted(statuses)),
        )
    ]

    class ConstantVector(gym.vector.VectorEnv):
        """N copies of the same observation; next-step autoreset (never triggered)."""

        metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

        def __init__(self, N):
            self.num_envs = N
            self.single_observation_space = Constant().observation_space
            self.single_action_space = Constant().action_space
            self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, N)
            self.action_space = gym.vector.utils.batch_space(self.single_action_space, N)
            self._X = np.tile(x, (N, 1))
            self._zeros, self._false = np.zeros(N), np.zeros(N, dtype=bool)

        def reset(self, *, seed=None, options=None):
            return self._X.copy(), {}

        def step(self, actions):
            return self._X.copy(), self._zeros.copy(), self._false.copy(), self._false.copy(), {}

    for N in sizes:
        venv = ConstantVector(N)
        vec = VectorSafetyFilterWrapper(venv, ctrl, dt=DT)
        vec.reset()
        Nu = np.tile(nu, (N, 1))
        X = np.tile(x, (N, 1))
        vcalls = max(4, calls // 8)  # the same path parameters for every N
        vtaus = []
        for _ in range(vcalls):
            vtaus.append(vec.tau)
            vec.step(Nu)
        vheld = vec.controller

        def vec_block(vec=vec, Nu=Nu, vcalls=vcalls, N=N):
            vec.reset()  # not timed
            t0 = time.perf_counter()
            for _ in range(vcalls):
                vec.step(Nu)
            return time.perf_counter() - t0, vcalls * N

        def batch_block(vheld=vheld, X=X, Nu=Nu, vtaus=vtaus, N=N):
            for k, Tau in enumerate(vtaus):
                vheld.step_batch(k * DT, X, Tau, Nu)
            return len(vtaus) * N

        def venv_block(venv=venv, Nu=Nu, vcalls=vcalls, N=N):
            for _ in range(vcalls):
                venv.step(Nu)
            return vcalls * N

        m = _median_us({"wrapper": vec_block, "step_batch": batch_block, "env": venv_block}, blocks)
        _, _, bi = vheld.step_batch(0.0, X, vtaus[-1], Nu)
        rows.append(
            dict(
                integration="VectorSafetyFilterWrapper.step",
                N=N,
                reference="ctrl.step_batch per row" + ("" if bi.vectorized else " (looped)"),
                integration_us=m["wrapper"],
                reference_us=m["step_batch"],
                env_us=m["env"],
                overhead_us=m["wrapper"] - m["step_batch"] - m["env"],
                status=",".join(sorted(set(bi.status.tolist()))),
            )
        )
    return rows


def _control_rows(sc, x, nu, calls: int, blocks: int) -> list[dict]:
    import control as ct

    from ...integrations.control import create_safety_iosystem

    rows = []
    goal = sc.path.endpoint
    pd = lambda t, s: -4.0 * (s[:2] - goal) - 4.0 * s[2:]  # noqa: E731
    inp, tau, state, none = np.r_[x, nu], np.array([0.4]), np.r_[x, 0.4], np.zeros(0)
    for label, dt in (("continuous", None), ("discrete", DT)):
        ctrl = PathFollowingController(sc.system, sc.path, sc.obstacles, nominal=pd, dt=dt)
        runs = [0]
        control = ctrl.control

        def counted(t, s, tau, nu=None, control=control, runs=runs):
            runs[0] += 1
            return control(t, s, tau, nu)

        ctrl.control = counted  # type: ignore[method-assign]
        shield, closed = create_safety_iosystem(ctrl)
        loop = _user_loop(ct, sc, shield, goal, dt)

        def shield_block(shield=shield):
            for k in range(calls):
                shield.output(k * 1e-3, tau, inp)
            return calls

        def step_block(ctrl=ctrl):
            for k in range(calls):
                ctrl.step(k * 1e-3, x, 0.4, nu)
            return calls

        def control_block(ctrl=ctrl):
            for k in range(calls):
                ctrl.control(k * 1e-3, x, 0.4, nu)
            return calls

        def closed_block(closed=closed):
            for k in range(calls):
                closed.dynamics(k * 1e-3, state, none)
            return calls

        def loop_block(loop=loop):
            for k in range(calls):
                loop.dynamics(k * 1e-3, state, none)
            return calls

        def own_block(ctrl=ctrl):  # what one right-hand side of closed computes: the nominal's step
            for k in range(calls):
                ctrl.control(k * 1e-3, x, 0.4)
            return calls

        m = _median_us(
            {
                "shield": shield_block,
                "step": step_block,
                "control": control_block,
                "closed": closed_block,
                "own": own_block,
                "loop": loop_block,
            },
            blocks,
        )
        per_eval = {}
        for key, fn in (("shield", shield.output), ("closed", closed.dynamics), ("loop", loop.dynamics)):
            runs[0] = 0
            fn(-1.0, tau if key == "shield" else state, inp if key == "shield" else none)
            per_eval[key] = runs[0]
        status = ctrl.step(0.0, x, 0.4, nu)[2].status
        rows.append(
            dict(
                integration=f"shield.output ({label})",
                N=1,
                reference="ctrl.step",
                integration_us=m["shield"],
                reference_us=m["step"],
                env_us=0.0,
                overhead_us=m["shield"] - m["step"],
                status=status,
                control_us=m["control"],
                controller_runs=per_eval["shield"],
            )
        )
        rows.append(
            dict(
                integration=f"closed.dynamics ({label})",
                N=1,
                reference="ctrl.control (own nominal)",
                integration_us=m["closed"],
                reference_us=m["own"],
                env_us=0.0,
                overhead_us=m["closed"] - m["own"],
                status=ctrl.step(0.0, x, 0.4)[2].status,
                controller_runs=per_eval["closed"],
            )
        )
        rows.append(
            dict(
                integration=f"interconnect([plant, pd, shield]) ({label})",
                N=1,
                reference="ctrl.control (own nominal)",
                integration_us=m["loop"],
                reference_us=m["own"],
                env_us=0.0,
                overhead_us=m["loop"] - m["own"],
                status=ctrl.step(0.0, x, 0.4)[2].status,
                controller_runs=per_eval["loop"],
            )
        )
    return rows


def _user_loop(ct, sc, shield, goal, dt):
    """A user's diagram: a plant block that outputs its state, a PD block, the shield (as in the docs)."""
    xs, us = [f"x[{i}]" for i in range(4)], ["u[0]", "u[1]"]
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    if dt is None:
        plant = ct.nlsys(lambda t, s, v, params=None: A @ s + B @ v, None, inputs=us, states=xs, outputs=xs)
    else:
        plant = ct.c2d(ct.ss(A, B, np.eye(4), 0, inputs=us, outputs=xs, states=xs), dt)
    nominal = ct.nlsys(
        None,
        lambda t, s, v, params=None: -4.0 * (v[:2] - goal) - 4.0 * v[2:],
        inputs=xs,
        outputs=["nu[0]", "nu[1]"],
        dt=0 if dt is None else dt,
    )
    return ct.interconnect([plant, nominal, shield], inplist=[], outlist=xs)


def run(calls: int = 50, blocks: int = 61, sizes=(8, 64), progress: bool | None = None) -> list[dict]:
    """The rows of the table (times in us per step; per sub-environment / row for N > 1).

    ``progress``: a bar on stderr, one step for the Gymnasium rows and one for python-control's;
    True draws it, False does not, None (default) draws it when stderr is a terminal.
    """
    draw = check_progress(progress)
    sc, x, nu = _scene()
    rows = []
    with progress_bar(2, "bench --integrations", draw, unit="part") as bar:
        bar.set_postfix_str("Gymnasium wrappers")
        try:
            rows += _gym_rows(sc, x, nu, calls, blocks, sizes)
        except ImportError as exc:  # the gym extra is missing
            print(f"skipped the Gymnasium rows: {exc}")
        bar.update()
        bar.set_postfix_str("python-control shield")
        try:
            rows += _control_rows(sc, x, nu, calls, blocks)
        except ImportError as exc:  # the control extra is missing
            print(f"skipped the python-control rows: {exc}")
        bar.update()
    return rows


def format_rows(rows: list[dict]) -> str:
    """The table: the integration's time, the reference's, the environment's, the overhead."""
    out = [
        f"{'integration':<46} {'N':>4} {'us/step':>9} {'reference':<34} {'us/step':>9} "
        f"{'env us':>7} {'overhead us':>11} {'ratio':>6} {'runs':>4}  status"
    ]
    for r in rows:
        out.append(
            f"{r['integration']:<46} {r['N']:>4d} {r['integration_us']:>9.1f} {r['reference']:<34} "
            f"{r['reference_us']:>9.1f} {r['env_us']:>7.1f} {r['overhead_us']:>11.1f} "
            f"{r['integration_us'] / r['reference_us']:>6.2f} {r.get('controller_runs', 1):>4d}  "
            f"{r['status']}"
        )
    return "\n".join(out)


def main(args) -> int:
    """``mininav bench --integrations`` (``--quick``: fewer blocks; ``--json PATH``: the rows)."""
    quick = bool(getattr(args, "quick", False))
    rows = run(
        calls=50,
        blocks=9 if quick else 61,
        progress=False if getattr(args, "no_progress", False) else None,
    )
    print(format_rows(rows))
    path = getattr(args, "json", None)
    if path:
        write_json(rows, path)
    return 0
