"""A controller's discrete linear law, saturated and with back-calculation, as Drake blocks.

Every controller of ``CONTROLLERS`` is, in its small-signal regime, one discrete state-space law
sampled every ``period_s``

    x[k+1] = A x[k] + B v[k],    u[k] = C x[k] + D v[k],    v = [r, y, p, w]

with the inputs ``INPUTS``: r the rod position command [in], y the measured rod position [in],
p the load pressure P1 - P2 [psi] (zero columns if the law does not use it), w the previous
sample's saturation excess sat(u[k-1]) - u[k-1] [mA] (back-calculation anti-windup, zero in
the small-signal regime), and u the servo current [mA] before the amplifier's limit. The
sampled-data analysis uses (A, B, C, D) as they are (``analysis.sampled_data``); the loop uses
the same matrices through :func:`add_discrete_law`, so simulation and analysis share one law.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import LinearSystem, MatrixGain, Multiplexer, Saturation

from drake_lvdt.validation import ParameterError, check_positive

#: The law's inputs, in order.
INPUTS = ("rod_position_command", "measured_rod_position", "load_pressure", "saturation_excess")
R, Y, P, W = range(4)


def check_law(law) -> tuple:
    """(A, B, C, D) as float arrays of consistent shapes (one output, the four ``INPUTS``).

    Parameters
    ----------
    law : tuple
        (A, B, C, D) of the law: one output, the four ``INPUTS``.
    """
    a, b, c, d = (np.atleast_2d(np.asarray(m, dtype=float)) for m in law)
    n = a.shape[0]
    if a.shape != (n, n) or b.shape != (n, len(INPUTS)) or c.shape != (1, n) or \
            d.shape != (1, len(INPUTS)):
        raise ParameterError("controller law", [m.shape for m in (a, b, c, d)],
                             f"is invalid: need A (n, n), B (n, {len(INPUTS)}), C (1, n), "
                             f"D (1, {len(INPUTS)})")
    return a, b, c, d


def uses(law, column: int) -> bool:
    """Whether input ``column`` of the law enters it at all.

    Parameters
    ----------
    law : tuple
        (A, B, C, D) of the law.
    column : int
        Index of the input in ``INPUTS``.
    """
    _, b, _, d = check_law(law)
    return bool(np.any(b[:, column]) or np.any(d[:, column]))


def add_discrete_law(builder, law, period_s: float, current_limit_ma: float,
                     prefix: str = "") -> dict:
    """The law, sampled every ``period_s`` (offset 0), as C++ blocks added to ``builder``.

    One discrete LinearSystem holds [x, u] (u the unsaturated output of the last update) and
    reads [r, y, (p,) u_sat], u_sat the held, saturated current fed back from the limit after
    it, so that w = u_sat - u needs no algebraic loop and no separate hold:

        x <- A x + B_v v + B_w (u_sat - u),   u <- C x + D_v v + D_w (u_sat - u)

    both from the pre-update values (Drake's simultaneous-event semantics: the update at t_k
    reads continuous inputs at t_k and upstream discrete outputs before their own updates).
    Its output is the state's u (no direct feedthrough), held until the next update.

    Returns the input ports by name (``rod_position_command``, ``measured_rod_position`` and,
    if the law uses it, ``load_pressure``) and the output ``servo_current`` [mA].

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the blocks are added to.
    law : tuple
        (A, B, C, D) of the law (``INPUTS`` in, servo current in mA out).
    period_s : float
        Sample period of the law, s.
    current_limit_ma : float
        The servo amplifier's current limit, mA.
    prefix : str
        Prefix of the blocks' names.
    """
    check_positive("period_s", period_s, "s")
    check_positive("current_limit_ma", current_limit_ma, "mA")
    a, b, c, d = check_law(law)
    used = [k for k in (R, Y, P) if k != P or uses(law, P)]
    bv, bw = b[:, used], b[:, W:W + 1]
    dv, dw = d[:, used], d[:, W:W + 1]
    a_aug = np.block([[a, -bw], [c, -dw]])
    b_aug = np.block([[bv, bw], [dv, dw]])
    c_aug = np.zeros((1, a_aug.shape[0]))
    c_aug[0, -1] = 1.0
    inputs = builder.AddNamedSystem(prefix + "inputs", Multiplexer([1] * (len(used) + 1)))
    law_block = builder.AddNamedSystem(prefix + "law", LinearSystem(
        a_aug, b_aug, c_aug, np.zeros((1, b_aug.shape[1])), period_s))
    lim = current_limit_ma
    limit = builder.AddNamedSystem(prefix + "current_limit", Saturation([-lim], [lim]))
    builder.Connect(limit.get_output_port(), inputs.get_input_port(len(used)))
    builder.Connect(inputs.get_output_port(0), law_block.get_input_port())
    builder.Connect(law_block.get_output_port(), limit.get_input_port())
    ports = {INPUTS[k]: inputs.get_input_port(i) for i, k in enumerate(used)}
    ports["servo_current"] = limit.get_output_port()
    return ports


def add_load_pressure(builder, chamber_pressures_port, name: str = "load_pressure"):
    """P1 - P2 [psi] from the actuator's ``chamber_pressures`` output.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the block is added to.
    chamber_pressures_port : OutputPort
        The actuator's ``chamber_pressures`` output [psi, 2].
    name : str
        Name of the block.
    """
    gain = builder.AddNamedSystem(name, MatrixGain(np.array([[1.0, -1.0]])))
    builder.Connect(chamber_pressures_port, gain.get_input_port())
    return gain.get_output_port()

