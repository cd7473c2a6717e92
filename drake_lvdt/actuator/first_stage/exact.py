"""The EHSV first stage solved exactly between servo-current updates.

Torque motor, armature-flapper (eq. 3.40) and spool (eq. 3.42) are linear in
z = [x_f, x_f', x_s] with the amplifier-limited current i as input:

    z' = A z + b i,     A = [[0, 1, 0], [-K/J, -B/J, -K_fw/J], [K_f/A_s, 0, 0]],  b = [0, Kt/J, 0]

and in the loop the current is held by the PID between its samples (every T = 2 ms). Between
t_k and t_k + T the solution is therefore closed-form,

    z(t_k + tau) = z_inf + e^{A tau} (z_k - z_inf),      z_inf = -A^-1 b i_k,

so the first stage needs no integration:

* a discrete C++ block steps z_k -> z_{k+1} = Phi z_k + Gamma i_k at the update instants
  (Phi = e^{A T}, Gamma = A^-1 (Phi - I) b) and holds it, with t_k (``add_exact_first_stage``);
* a symbolic block evaluates x_s(t) with the modal form of e^{A tau}:
  x_s = x_s,inf + e^{sigma tau} (alpha cos(omega tau) + beta sin(omega tau)) + gamma e^{lambda tau}
  (the armature pair sigma +- j omega, 732 Hz, and the spool pole lambda), where
  [alpha, beta, gamma] = M (z_k - z_inf) and x_s,inf come from the C++ block.

Why: the armature pair (|s| = 4300 1/s) is what limits an explicit integrator of the 7-state
actuator to ~0.3 ms steps; solved exactly, the integrator only sees the hydraulics. This is the
same model as ``first_stage="continuous"`` (tests compare them), valid as long as the current
changes only at the update instants, which is what a sampled controller's output does, and
starting from rest (zero current and first stage before t = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pydrake.math as dm
from pydrake.symbolic import Variable
from pydrake.systems.primitives import AffineSystem, Saturation, SymbolicVectorSystem

from drake_lvdt.actuator.ehsv import first_stage_matrices
from drake_lvdt.actuator.first_stage.formulation import FirstStage
from drake_lvdt.actuator.hydraulics import add_hydraulics, set_hydraulic_state
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.numerics.lti import zoh_invertible
from drake_lvdt.validation import ParameterError, check_positive


@dataclass(frozen=True)
class ExactFirstStage(FirstStage, name="exact", label="exact (closed form)", color="tab:blue",
                      doc="the first stage solved in closed form between current updates"):
    """No parameters: the hold period is the controller's sample period."""

    held_current = True

    def add(self, builder, p: ActuatorParams, hold_period_s: float, prefix: str = ""):
        solution = held_current_solution(p, hold_period_s)
        return add_hydraulics(builder, p, lambda b: add_exact_first_stage(b, p, solution, prefix),
                              prefix)

    def set_state(self, system, context, x0, p: ActuatorParams) -> None:
        set_hydraulic_state(context, x0, p, "exact")


@dataclass(frozen=True)
class HeldCurrentSolution:
    """Everything the closed form needs, computed once from the parameters.

    Parameters
    ----------
    period_s : float
        The hold period T, s.
    phi : np.ndarray
        e^{A T}, 3 x 3.
    gamma : np.ndarray
        A^-1 (e^{A T} - I) b, 3.
    z_per_ma : np.ndarray
        z_inf per mA of current, -A^-1 b ([in, in/s, in] per mA; spool entry Kt / K_fw).
    sigma : float
        Real part of the armature pair sigma +- j omega, 1/s.
    omega : float
        Imaginary part of the armature pair, rad/s.
    spool_pole : float
        The real pole lambda, 1/s.
    modal : np.ndarray
        M, 3 x 3: [alpha, beta, gamma] = M (z_k - z_inf).
    """

    period_s: float
    phi: np.ndarray            # e^{A T}
    gamma: np.ndarray          # A^-1 (e^{A T} - I) b
    z_per_ma: np.ndarray       # z_inf / i = -A^-1 b   (spool entry: Kt / K_fw)
    sigma: float               # armature pair sigma +- j omega [1/s]
    omega: float
    spool_pole: float          # real pole [1/s]
    modal: np.ndarray          # M: [alpha, beta, gamma] = M (z_k - z_inf)


def held_current_solution(p: ActuatorParams, period_s: float) -> HeldCurrentSolution:
    """The closed form's matrices and modes for the actuator ``p`` and the hold period
    ``period_s``.

    Parameters
    ----------
    p : ActuatorParams
        The actuator's first-stage parameters (an underdamped armature is required).
    period_s : float
        The hold period T (the controller's period), s, > 0.
    """
    check_positive("period_s", period_s, "s")
    a, b = first_stage_matrices(p)
    lam, vec = np.linalg.eig(a)
    pairs = [k for k in range(3) if lam[k].imag > 0]
    reals = [k for k in range(3) if lam[k].imag == 0]
    if len(pairs) != 1 or len(reals) != 1:
        raise ParameterError("first_stage", "exact",
                             "needs an underdamped armature (one complex pole pair); the "
                             f"parameters give poles {np.round(lam, 1)}: use "
                             "first_stage='continuous'")
    inv = np.linalg.inv(vec)
    e_spool = vec[2, :]                     # x_s = row 2 of V e^{Lambda tau} V^-1 w
    kp, kr = pairs[0], reals[0]
    pair_row = e_spool[kp] * inv[kp, :]     # conj pair adds its conjugate: 2 Re(.)
    modal = np.array([2.0 * pair_row.real, -2.0 * pair_row.imag,
                      (e_spool[kr] * inv[kr, :]).real])
    phi, gamma = zoh_invertible(a, b[:, None], period_s)
    gamma = gamma[:, 0]
    return HeldCurrentSolution(period_s, phi, gamma, -np.linalg.solve(a, b),
                               float(lam[kp].real), float(lam[kp].imag), float(lam[kr].real),
                               modal)


def spool_between_updates(tau, z_k, current_ma, s: HeldCurrentSolution):
    """Spool position [in] at ``tau`` s after an update, from the state ``z_k`` at the update
    and the (amplifier-limited) current held since. Generic arithmetic: floats, AutoDiffXd,
    symbolic.Expression.

    Parameters
    ----------
    tau : float, AutoDiffXd or Expression
        Time since the update, s.
    z_k : sequence
        First-stage state [x_f in, x_f' in/s, x_s in] at the update.
    current_ma : float, AutoDiffXd or Expression
        The amplifier-limited current held since the update, mA.
    s : HeldCurrentSolution
        The closed form.
    """
    return spool_from_modal(tau, modal_coefficients(z_k, current_ma, s), s)


def modal_coefficients(z_k, current_ma, s: HeldCurrentSolution):
    """[alpha, beta, gamma, x_s,inf]: linear in (z_k, i), so a C++ block computes them once per
    update (``modal_output_matrices``).

    Parameters
    ----------
    z_k : sequence
        First-stage state [x_f in, x_f' in/s, x_s in] at the update.
    current_ma : float, AutoDiffXd or Expression
        The amplifier-limited current held since the update, mA.
    s : HeldCurrentSolution
        The closed form.
    """
    w = [z_k[n] - s.z_per_ma[n] * current_ma for n in range(3)]
    return [sum(s.modal[r, n] * w[n] for n in range(3)) for r in range(3)] + [
        s.z_per_ma[2] * current_ma]


def modal_output_matrices(s: HeldCurrentSolution):
    """(C, D) with [alpha, beta, gamma, x_s,inf, t_k + T] = C [z_k, t_k + T] + D i.

    Parameters
    ----------
    s : HeldCurrentSolution
        The closed form.
    """
    c = np.zeros((5, 4))
    d = np.zeros((5, 1))
    c[:3, :3] = s.modal
    d[:3, 0] = -s.modal @ s.z_per_ma
    d[3, 0] = s.z_per_ma[2]
    c[4, 3] = 1.0
    return c, d


def spool_from_modal(tau, coefficients, s: HeldCurrentSolution):
    """x_s = x_s,inf + e^{sigma tau} (alpha cos(omega tau) + beta sin(omega tau))
    + gamma e^{lambda tau}.

    Parameters
    ----------
    tau : float, AutoDiffXd or Expression
        Time since the update, s.
    coefficients : sequence
        [alpha, beta, gamma, x_s,inf] (``modal_coefficients``), in.
    s : HeldCurrentSolution
        The closed form.
    """
    alpha, beta, gamma, x_inf = coefficients
    return (x_inf + dm.exp(s.sigma * tau) * (alpha * dm.cos(s.omega * tau)
                                             + beta * dm.sin(s.omega * tau))
            + gamma * dm.exp(s.spool_pole * tau))


def add_exact_first_stage(builder, p: ActuatorParams, s: HeldCurrentSolution, prefix: str = ""):
    """Servo amplifier, the sampled first stage and the closed-form spool:

        servo_amplifier (saturation) -> i
        first_stage_step (discrete AffineSystem, period T): state h = [z_k (3), t_k + T],
            h <- [Phi z_k + Gamma i, t_k + 2T]; output [alpha, beta, gamma, x_s,inf, t_k + T]
            (``modal_coefficients``: linear in h and i)
        spool_between_updates (SymbolicVectorSystem): those and t -> x_s(t)

    The update at t_(k+1) reads the current held over the interval just ended (Drake's updates
    read pre-update values), so it reproduces the continuous first stage exactly at the update
    instants, while the output passes the current held from t_k on. Holding t_k + T (not t_k)
    makes the zero default state the rest state before the update at t = 0. The spool is a
    block of its own because Drake evaluates a repeated subexpression every time and the valve
    uses the spool eight times; it carries one unused constant state, since drake 1.51.1 aborts
    on a SymbolicVectorSystem without continuous state in a continuous diagram. (Measured:
    the modal coefficients from the C++ block, rather than the symbolic one, make the ideal
    loop ~10 % faster.)

    Block names are prefixed by ``prefix``. Returns ``(spool_position_output_port,
    servo_current_input_port)``.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the blocks are added to.
    p : ActuatorParams
        The actuator (its current limit).
    s : HeldCurrentSolution
        The closed form (``held_current_solution``).
    prefix : str
        Prefix of the blocks' names.
    """
    lim = p.current_limit_ma
    amp = builder.AddNamedSystem(prefix + "servo_amplifier", Saturation([-lim], [lim]))
    a = np.eye(4)
    a[:3, :3] = s.phi
    b = np.zeros((4, 1))
    b[:3, 0] = s.gamma
    c, d = modal_output_matrices(s)
    step = builder.AddNamedSystem(prefix + "first_stage_step", AffineSystem(
        a, b, np.array([0.0, 0.0, 0.0, s.period_s]), c, d, np.zeros(5), s.period_s))
    t = Variable("t")
    u = [Variable(n) for n in ("alpha", "beta", "gamma", "spool_final", "t_k_plus_period")]
    unused = Variable("unused")
    spool = builder.AddNamedSystem(prefix + "spool_between_updates", SymbolicVectorSystem(
        time=t, state=[unused], input=u, dynamics=[0.0 * unused],
        output=[spool_from_modal(t - u[4] + s.period_s, u[:4], s)]))
    builder.Connect(amp.get_output_port(), step.get_input_port())
    builder.Connect(step.get_output_port(), spool.get_input_port(0))
    return spool.get_output_port(0), amp.get_input_port()
