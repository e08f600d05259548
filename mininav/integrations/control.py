"""python-control interop: the controller as I/O systems (``pip install mininav[control]``).

:func:`create_safety_iosystem` is modelled on ``control.create_statefbk_iosystem``.
It returns

* ``shield``: inputs ``[x; nu]`` (the state and the action to filter), output
  ``u``, one state ``tau`` (the path parameter, eq. 19);
* ``closed``: the plant with the shield and the controller's own nominal (or
  its explicit law), no inputs, states ``[x; tau]`` and outputs ``[x; u]``.

No algebraic loop.  python-control's ``interconnect`` resolves the static
signals by iterating the blocks' outputs to a fixed point and reports
"algebraic loop detected" when that takes more passes than there are blocks.
The shield has direct feedthrough (``u`` depends on ``x`` and ``nu`` at the same
instant), so the block that feeds it ``x`` must not feed through: the plant
block here outputs its state alone (its output does not depend on ``u``).
A nominal block may feed through from ``x`` to ``nu``; ``nu`` must then not
depend on ``u``.

The cost of a shield block.  Each evaluation of an interconnected system
starts that fixed point from zero internal signals and recomputes every
block's output once per pass, until the signals settle.  The shield caches
its step on its arguments, but the passes give it different ones: in
``interconnect([plant, nominal, shield])`` it runs the controller three times
per evaluation (at ``x = 0, nu = 0``; at ``x`` with the nominal's output at
``x = 0``; at ``x`` and the settled ``nu``), only the last of which reaches the
plant.  ``closed`` is one system, not such an interconnect, and runs the
controller once per evaluation (``mininav bench --integrations``).

Continuous shield or zero-order hold.  With ``ctrl.dt = None`` the shield is a
continuous-time system: ``u(t)`` is recomputed at every instant the integrator
asks, as in :func:`mininav.simulate`.  A real controller samples: with
``ctrl.dt = h`` (``PathFollowingController(..., dt=h)`` or ``ctrl.for_period(h)``)
the shield and the closed loop are discrete-time systems of period ``h``; ``u``
is held over each period, the plant is its exact zero-order-hold model
(a matrix exponential for :class:`~mininav.LinearSystem`, an ODE solve
otherwise), and the controller designed for ``h`` keeps safety between samples.

Sizes and finiteness.  python-control hands the update and output functions the
arrays it was given: ``shield.output(t, tau, u)`` and ``shield.dynamics(...)``
pass a user's ``u`` through as it is, and ``input_output_response`` checks an
input ``U`` against the declared inputs.  So every function checks its own state
and input: a wrong length raises :class:`~mininav.InvalidArgumentError` naming the
signal and the length expected, and a state ``x`` that is not finite (NaN from a
diverged plant) raises one naming the state, since there is no input to fall
back on (the explicit law at NaN is NaN; a non-finite ``nu`` falls back to the
explicit law as in every loop, code ``"nominal_nonfinite"``).  One size python-
control decides alone: ``input_output_response(closed, T, X0=...)`` pads a short
``X0`` with zeros before any function of the system sees it (warning only when
its last entry is not 0), so give all ``n + 1`` entries, ``X0=np.r_[x0, tau0]``.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidArgumentError

__all__ = ["create_safety_iosystem"]


def _import_control():
    try:
        import control
    except ImportError as exc:  # pragma: no cover - exercised without the extra
        raise ImportError("mininav.control needs python-control: pip install 'mininav[control]'") from exc
    return control


class _Shield:
    """The controller at ``(t, x, tau[, nu])``, cached: python-control asks the update and the
    output functions at the same arguments, several times per right-hand side.

    ``signal`` and ``state`` name the input and the state in the errors (``"the shield's input
    [x; nu]"``, ``"the shield's state tau"``); the sizes and the finiteness of ``x`` are checked
    whenever the arguments change.
    """

    def __init__(self, ctrl, external: bool, signal: str, state: str) -> None:
        self._control = ctrl.control
        self._n = ctrl.system.n
        # the explicit law's shield (solver=None) takes x alone: no QP, no action to filter
        self._size = ctrl.system.n + (ctrl.system.m if external and ctrl.filter is not None else 0)
        self._external = external
        self._signal, self._state = signal, state
        self._key: tuple | None = None
        self._out = None

    def __call__(self, t, tau, u):
        tau = np.asarray(tau, dtype=float).reshape(-1)
        inp = np.asarray(u, dtype=float).reshape(-1)
        key = (float(t), tau.tobytes(), inp.tobytes())
        if key != self._key:
            if tau.shape != (1,):
                raise InvalidArgumentError(f"{self._state} must have length 1, got length {tau.size}")
            if inp.shape != (self._size,):
                raise InvalidArgumentError(
                    f"{self._signal} must have length {self._size}, got length {inp.size}"
                )
            x = np.ascontiguousarray(inp[: self._n])
            if not np.all(np.isfinite(x)):
                raise InvalidArgumentError(
                    f"{self._signal}: the state x = {x.tolist()} is not finite (the plant diverged, or a "
                    "NaN reached it): the controller has no input to give there, not even the explicit law"
                )
            nu = np.ascontiguousarray(inp[self._n :]) if self._external else None
            tau_k = min(max(float(tau[0]), 0.0), np.inf)
            self._out = self._control(float(t), x, tau_k, nu)
            self._key = key
        return self._out


def _zoh_plant(system, h: float):
    """``x_{k+1}`` from ``(x_k, u_k)`` held over ``h`` seconds: exact for a linear plant (the ZOH pair),
    else the sampled design's hold integrator, as the simulators run it."""
    from ..model.discrete import held_flow, zoh
    from ..model.systems import LinearSystem

    if isinstance(system, LinearSystem):
        Ad, Bd = zoh(system, h)
        return lambda x, u: Ad @ x + Bd @ u
    ends = np.array([0.0, h])

    def step(x, u):
        X = held_flow(system, np.asarray(x, dtype=float), np.asarray(u, dtype=float), ends)[0]
        return np.full(len(x), np.nan) if X is None else X[-1]

    return step


def create_safety_iosystem(ctrl, *, name: str = "mininav"):
    """The controller as python-control I/O systems: ``(shield, closed)``.

    Parameters
    ----------
    ctrl : PathFollowingController
        Its ``dt`` decides the time base: None gives continuous-time systems,
        ``dt = h`` [s] discrete-time systems of period ``h`` (zero-order hold).
    name : str
        Prefix of the systems' names (``"<name>_shield"``, ``"<name>_closed"``).

    Returns
    -------
    shield : control.NonlinearIOSystem
        Inputs ``x[0..n-1]`` and ``nu[0..m-1]`` (the action to filter; with
        ``solver=None`` there is no QP and the shield takes ``x`` alone and
        gives the explicit law), outputs ``u[0..m-1]``, state ``tau``.  Start
        it at ``tau = 0``.
    closed : control.NonlinearIOSystem
        The plant, the shield and ``ctrl``'s own nominal (or its explicit
        law) as one system: no inputs, states ``[x; tau]``, outputs
        ``[x; u]``; the controller runs once per evaluation.
        ``control.input_output_response(closed, T, X0=np.r_[x0, 0.0])``
        reproduces ``mn.simulate(ctrl, x0)`` (give tight ``solve_ivp_kwargs``,
        e.g. ``{"method": "LSODA", "rtol": 1e-8, "atol": 1e-10}``, for a close match).

    Raises
    ------
    InvalidArgumentError
        ``ctrl`` is not a :class:`~mininav.PathFollowingController`; and, when
        python-control evaluates a system, an input or a state of the wrong
        length (naming it and the length expected), or a state ``x`` that is
        not finite (see the module's notes: python-control pads a short ``X0``
        itself, before the system sees it).
    ImportError
        python-control is not installed (``pip install 'mininav[control]'``).
    """
    ct = _import_control()
    if not (hasattr(ctrl, "control") and hasattr(ctrl, "system") and hasattr(ctrl, "governor")):
        raise InvalidArgumentError(
            f"ctrl must be a mininav.PathFollowingController, got {type(ctrl).__name__}"
        )
    system = ctrl.system
    n, m = system.n, system.m
    h = ctrl.dt
    governor = ctrl.governor
    xs = [f"x[{i}]" for i in range(n)]
    us = [f"u[{i}]" for i in range(m)]
    nus = [f"nu[{i}]" for i in range(m)] if ctrl.filter is not None else []

    def blocks(external: bool, label: str):
        signal = (
            f"the shield's input [x; nu] (n + m = {n} + {m})"
            if external and nus
            else f"the shield's input x (n = {n})"
        )
        call = _Shield(ctrl, external, signal, "the shield's state tau")
        if h is None:

            def update(t, tau, u, params=None):
                return np.array([call(t, tau, u).tau_dot])
        else:

            def update(t, tau, u, params=None):
                return np.array([governor.advance(float(tau[0]), call(t, tau, u).tau_dot, h)])

        def output(t, tau, u, params=None):
            return call(t, tau, u).u

        return ct.nlsys(
            update,
            output,
            inputs=xs + (nus if external else []),
            outputs=us,
            states=["tau"],
            dt=0 if h is None else h,
            name=label,
        )

    shield = blocks(True, f"{name}_shield")
    f, g = system.f, system.g
    own = _Shield(ctrl, False, f"the closed loop's state [x; tau] (n + 1 = {n + 1})", "its tau")

    def state(s):
        s = np.asarray(s, dtype=float).reshape(-1)
        if s.shape != (n + 1,):
            raise InvalidArgumentError(
                f"the closed loop's state [x; tau] must have length n + 1 = {n + 1}, got length {s.size} "
                f"(X0 = np.r_[x0, tau0])"
            )
        return s

    if h is None:

        def closed_update(t, s, u, params=None):
            s = state(s)
            x, tau = s[:n], s[n:]
            out = own(t, tau, x)
            return np.r_[f(x) + g(x) @ out.u, out.tau_dot]
    else:
        zoh = _zoh_plant(system, h)

        def closed_update(t, s, u, params=None):
            s = state(s)
            x, tau = s[:n], s[n:]
            out = own(t, tau, x)
            return np.r_[zoh(x, out.u), governor.advance(float(tau[0]), out.tau_dot, h)]

    def closed_output(t, s, u, params=None):
        s = state(s)
        return np.r_[s[:n], own(t, s[n:], s[:n]).u]

    # One system, not an interconnect of a plant block and a shield block: interconnect's fixed point
    # starts each evaluation from zero internal signals, which would run the controller a second time,
    # at x = 0, in every right-hand side.
    closed = ct.nlsys(
        closed_update,
        closed_output,
        inputs=[],
        states=xs + ["tau"],
        outputs=xs + us,
        dt=0 if h is None else h,
        name=f"{name}_closed",
    )
    return shield, closed
