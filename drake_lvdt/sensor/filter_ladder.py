"""A transient-filter channel as an RC ladder with clamps: the one netlist of each filter.

Per channel::

    pin --R_0-- node 1 --R_1-- node 2 ... node n (output, to the range converter)
                  |              |
             C_1 || clamp_1  C_2 || clamp_2          (to ground)

KCL at node j: C_j dv_j/dt = i_(j-1) - i_clamp,j(v_j) - i_j, with i_0 = i_in the current
into the pin (it flows through R_0 into node 1), i_j = (v_j - v_(j+1)) / R_j between nodes and
i_n = i_load, drawn by the next stage; the pin's voltage is v_1 + R_0 i_in. A clamp (varistor,
TVS) is any element with ``current(v)`` (numpy or pydrake.symbolic), or None.

From this description: the continuous two-channel Drake block (:func:`make_ladder_filter`), the
frame front end's linear network (:meth:`Ladder.conductances`: the clamps off, they conduct
~1e-10 A at signal level) and the nonlinear injection circuits (``sensor.lightning``). The
phasor solutions (``sensor.phasor``, ``complete_filter.solve_complete_steady_state``) are
written independently, as the check of all three.

A transient filter is a subclass of :class:`TransientFilter` (in ``TRANSIENT_FILTERS``): its
``network`` is its ladder, ``make_system()`` the two-channel continuous Drake block built from
it (inputs ``secondary_currents`` and ``load_currents`` [A, 2], outputs ``output_voltages``
and ``input_voltages`` [V, 2]), ``ladder()`` its linear small-signal network for the frame
front end, ``steady_state(x, load, lvdt, converter)`` its phasor solution (written
independently), ``default_converter()`` the range converter designed for its output and
``clamps`` whether it has nonlinear clamps for lightning injection.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Variable
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer, SymbolicVectorSystem

from drake_lvdt.registry import Registry, Variant

TRANSIENT_FILTERS = Registry("transient filter", modules=(
    "drake_lvdt.sensor.transient_filter", "drake_lvdt.sensor.complete_filter"))


@dataclass(frozen=True)
class Ladder:
    """``series_ohm``: R_0 (pin to node 1), then R_j (node j to node j + 1); ``capacitance_f``
    and ``clamps``: per node, its capacitance to ground and its clamp (or None).

    Parameters
    ----------
    series_ohm : tuple of float
        Series resistances, ohm: R_0 (pin to node 1), then R_j (node j to node j + 1).
    capacitance_f : tuple of float
        Each node's capacitance to ground, F.
    clamps : tuple
        Each node's clamp (an object with ``current(v)`` in A of the node voltage in V), or None.
    """

    series_ohm: tuple
    capacitance_f: tuple
    clamps: tuple

    @property
    def nodes(self) -> int:
        return len(self.capacitance_f)

    def conductances(self) -> tuple:
        """(pin-to-node conductance [S], node capacitances [F], node-to-node conductances
        [S]): the linear network of the frame front end (the clamps off)."""
        return (1.0 / self.series_ohm[0], self.capacitance_f,
                tuple(1.0 / r for r in self.series_ohm[1:]))

    def clamp_currents(self, v) -> list:
        """The clamps' currents [A] at node voltages ``v`` (one per node), for the nodes
        that have one.

        Parameters
        ----------
        v : sequence of float or symbolic
            Node voltages, V, one per node.
        """
        return [c.current(vj) for c, vj in zip(self.clamps, v) if c is not None]

    def derivatives(self, v, i_in, i_load, nonlinear: bool = True) -> list:
        """dv_j/dt of one channel at node voltages ``v`` (one per node), with ``i_in`` into
        the pin and ``i_load`` out of the output node; ``nonlinear`` False leaves the clamps
        out. Generic arithmetic (floats or symbolic expressions).

        Parameters
        ----------
        v : sequence of float or symbolic
            Node voltages of one channel, V, one per node.
        i_in : float or symbolic
            Current into the pin, A.
        i_load : float or symbolic
            Current drawn out of the output node by the next stage, A.
        nonlinear : bool
            False leaves the clamps out.
        """
        out, inflow = [], i_in
        for j, (cap, clamp) in enumerate(zip(self.capacitance_f, self.clamps)):
            outflow = (v[j] - v[j + 1]) / self.series_ohm[j + 1] if j + 1 < self.nodes \
                else i_load
            if clamp is not None and nonlinear:
                out.append((inflow - clamp.current(v[j]) - outflow) / cap)
            else:
                out.append((inflow - outflow) / cap)
            inflow = outflow
        return out


def make_ladder_filter(ladder: Ladder, name: str):
    """Two-channel filter of ``ladder``, clamps included: inputs ``secondary_currents`` [A, 2]
    (into the pins) and ``load_currents`` [A, 2] (drawn by the next stage); outputs
    ``output_voltages`` [V, 2] (the output nodes', state only) and ``input_voltages`` [V, 2]
    (the pins' v_1 + R_0 i_in, seen by the LVDT). States: node 1 (a, b), node 2 (a, b), ...

    Parameters
    ----------
    ladder : Ladder
        The netlist of one channel.
    name : str
        Name of the Drake diagram.
    """
    n = ladder.nodes
    v = [[Variable(f"v{j + 1}_{c}") for c in "ab"] for j in range(n)]
    u = [Variable("i_in_a"), Variable("i_in_b"), Variable("i_load_a"), Variable("i_load_b")]
    d = [ladder.derivatives([v[j][k] for j in range(n)], u[k], u[2 + k]) for k in range(2)]
    states = [x for node in v for x in node]
    nodes = SymbolicVectorSystem(state=states, input=u,
                                 dynamics=[d[k][j] for j in range(n) for k in range(2)],
                                 output=states)
    nodes.set_name("filter_nodes")

    builder = DiagramBuilder()
    builder.AddSystem(nodes)
    inputs = builder.AddNamedSystem("filter_inputs", Multiplexer([2, 2]))
    builder.Connect(inputs.get_output_port(0), nodes.get_input_port(0))
    if n == 1:
        output = nodes.get_output_port(0)
    else:
        pick = builder.AddNamedSystem("output_nodes", MatrixGain(
            np.hstack([np.zeros((2, 2 * n - 2)), np.eye(2)])))
        builder.Connect(nodes.get_output_port(0), pick.get_input_port())
        output = pick.get_output_port()
    # the pins' voltage v_1 + R_0 i_in: a separate (C++) block, so the nodes stay
    # feedthrough-free
    both = builder.AddNamedSystem("nodes_and_current", Multiplexer([2 * n, 2]))
    builder.Connect(nodes.get_output_port(0), both.get_input_port(0))
    terminal = builder.AddNamedSystem("series_resistors", MatrixGain(np.hstack([
        np.eye(2), np.zeros((2, 2 * n - 2)), ladder.series_ohm[0] * np.eye(2)])))
    builder.ExportInput(inputs.get_input_port(0), "secondary_currents")
    builder.ExportInput(inputs.get_input_port(1), "load_currents")
    builder.ConnectInput("secondary_currents", both.get_input_port(1))
    builder.Connect(both.get_output_port(0), terminal.get_input_port())
    builder.ExportOutput(output, "output_voltages")
    builder.ExportOutput(terminal.get_output_port(), "input_voltages")
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


@dataclass(frozen=True)
class TransientFilter(Variant, registry=TRANSIENT_FILTERS, requires=("clamps",)):
    """A transient filter: its netlist (``network``) and what is built from it; ``clamps``:
    it has nonlinear clamps (varistor, TVS) for lightning injection."""

    @property
    @abc.abstractmethod
    def network(self) -> Ladder:
        """The netlist of one channel."""

    @abc.abstractmethod
    def make_system(self):
        """The two-channel continuous Drake block (``make_ladder_filter`` of ``network``)."""

    def ladder(self) -> tuple:
        """:meth:`Ladder.conductances` of ``network``: the frame front end's linear network."""
        return self.network.conductances()

    @abc.abstractmethod
    def steady_state(self, x: float, load: str, lvdt, converter):
        """The phasor solution at core position ``x`` [-1..1] with ``load`` (a
        ``phasor.SteadyState``).

        Parameters
        ----------
        x : float
            Normalised core position, -1..+1.
        load : str
            The secondaries' load: "meter" or "converter" (the simplified filter's
            ``phasor.solve_steady_state`` also takes "filter": the meter across its capacitors).
        lvdt : LvdtParams
            The LVDT.
        converter : RangeConverterParams
            The range converter (used for the "converter" load).
        """

    @abc.abstractmethod
    def default_converter(self):
        """The range converter designed for the filter's output."""
