"""Block diagrams of the model, drawn from the Drake diagrams the code builds.

``drake-lvdt diagram --out diagrams/`` writes, for each diagram of ``DIAGRAMS``, a graphviz
``.dot`` and its ``.svg`` and ``.png`` renderings (pydot, which needs graphviz's ``dot``).

Drake's own ``Diagram.GetGraphvizString`` is not used for the files because (a) its node ids
are process-wide system ids, so the text changes with whatever was built before in the same
process, (b) it draws the loggers as anonymous ``VectorLogSink`` boxes, and (c) primitives
(Gain, Sine, Multiplexer, ZeroOrderHold ...) show generic port names (u0, y0). Here the
diagram is walked instead (``GetSystems``, ``connection_map``, the exported-port locators):
one box per subsystem named by its system name, with its class and rate (blocks named
"group/block", as the loop's PID and actuator blocks, inside a box "group"); loggers dropped;
each generic port named after the physical signal it carries (the port it connects to, the
exported port, or the list of a (de)multiplexer's signals); units from ``PORT_UNITS``. The
output is deterministic, so ``tests/test_diagrams.py`` can compare the committed ``.dot``
files with what the code builds.
"""

from __future__ import annotations

import html
import re
from pathlib import Path

import pydot

from drake_lvdt.validation import ParameterError

from drake_lvdt.studies.study import Study

from drake_lvdt.studies.options import writable_dir

GENERIC_PORT = re.compile(r"^[uy]\d*$")
DROPPED_CLASSES = ("VectorLogSink",)
LOGGING_PREFIX = "log_"        # the loop's logging multiplexers (loop.LoopLog), dropped too
# Blocks named "group/block" (the loop's PID and actuator blocks) are drawn in a box "group".
GROUP_SEPARATOR = "/"
# One input, one output, the same physical signal (limited, sampled or copied).
SAME_SIGNAL_CLASSES = ("Saturation", "ZeroOrderHold", "PassThrough")

# Units of the physical signals, by port name (inch-pound-second actuator, SI circuit).
PORT_UNITS = {
    "rod_position_command": "in", "measured_rod_position": "in",
    "servo_current": "mA", "current_command": "mA", "rod_position": "in", "rod_velocity": "in/s",
    "spool_position": "in", "chamber_pressures": "psi", "surface_angle": "deg",
    "core_position": "1 = 5 in", "core_velocity": "1/s", "excitation_voltage": "V",
    "secondary_voltages": "V", "secondary_currents": "A", "primary_current": "A",
    "output_voltages": "V", "input_voltages": "V", "load_currents": "A",
    "input_currents": "A", "channel0_voltages": "V", "frame_voltages": "V",
    "frame_codes": "codes", "window_codes": "codes", "channel_amplitudes": "codes",
    "frame_valid": "0/1",
    "circuit_state": "A, V", "filter_output_voltages": "V",
    "spool_position_command": "in", "flapper_and_spool": "in",
    "fault_status": "status", "servo_enable": "0/1", "filter_output_frame": "V",
    "surface_command": "deg", "gated_current": "mA",
    "channel_values": "in", "channel_status": "status", "flight_phase": "0 ground, 1 flight",
    "arbiter_verdict": "valid, trust", "consolidated_value": "in",
    "redundancy_status": "status",
}

# Names for generic ports that no exported or connected port names (block name without its
# group, side, index).
SIGNAL_NAMES = {
    ("surface_command", "out", 0): "rod_position_command",
    ("law", "out", 0): "current_command",
    ("current_limit", "out", 0): "servo_current",
    ("first_stage_step", "out", 0): "spool_modal_coefficients",
    ("spool_between_updates", "out", 0): "spool_position",
    ("hydraulics", "out", 0): "[rod_position, rod_velocity, chamber_pressures, surface_angle]",
}

COLORS = {"continuous": "#e8f1fb", "discrete": "#fdf1e0", "mixed": "#eef7e8", "static": "#f4f4f4"}


# --- port naming --------------------------------------------------------------------------

def _port_maps(diagram):
    """sources[(sys, in_idx)] = output port; sinks[(sys, out_idx)] = [input ports];
    exported input/output names by internal port."""
    systems = [s for s in diagram.GetSystems() if type(s).__name__ not in DROPPED_CLASSES
               and not s.get_name().startswith(LOGGING_PREFIX)]
    keep = {id(s) for s in systems}
    edges = []
    for (sink_sys, in_idx), (src_sys, out_idx) in diagram.connection_map().items():
        if id(sink_sys) in keep and id(src_sys) in keep:
            edges.append((src_sys.get_output_port(int(out_idx)),
                          sink_sys.get_input_port(int(in_idx))))
    exported_in, exported_out = {}, {}
    for k in range(diagram.num_input_ports()):
        for sys, idx in diagram.GetInputPortLocators(diagram.get_input_port(k).get_index()):
            exported_in[(id(sys), int(idx))] = diagram.get_input_port(k).get_name()
    for k in range(diagram.num_output_ports()):
        sys, idx = diagram.get_output_port_locator(diagram.get_output_port(k).get_index())
        exported_out.setdefault((id(sys), int(idx)), diagram.get_output_port(k).get_name())
    return systems, edges, exported_in, exported_out


def _short_name(system) -> str:
    return system.get_name().rpartition(GROUP_SEPARATOR)[2]


def resolve_port_names(diagram):
    """Physical name of every port of the kept subsystems: its own name unless generic, then
    (in order) the exported port's name, the connected port's name, the other side's name for
    a same-signal primitive (saturation, hold, pass-through), or for a (de)multiplexer's
    vector side the bracketed list of its signals.

    Parameters
    ----------
    diagram : Diagram
        The Drake diagram.
    """
    systems, edges, exported_in, exported_out = _port_maps(diagram)
    names = {}
    src_of = {(id(b.get_system()), int(b.get_index())): a for a, b in edges}
    sinks_of = {}
    for a, b in edges:
        sinks_of.setdefault((id(a.get_system()), int(a.get_index())), []).append(b)

    def ports(s):
        return ([("in", s.get_input_port(i)) for i in range(s.num_input_ports())]
                + [("out", s.get_output_port(i)) for i in range(s.num_output_ports())])

    for s in systems:
        for side, p in ports(s):
            k = (id(s), int(p.get_index()))
            if not GENERIC_PORT.match(p.get_name()):
                names[(side,) + k] = p.get_name()
            elif (_short_name(s), side, int(p.get_index())) in SIGNAL_NAMES:
                names[(side,) + k] = SIGNAL_NAMES[(_short_name(s), side, int(p.get_index()))]
            elif side == "in" and k in exported_in:
                names[(side,) + k] = exported_in[k]
            elif side == "out" and k in exported_out:
                names[(side,) + k] = exported_out[k]
    for _ in range(4):  # propagate along connections and through (de)multiplexers
        for s in systems:
            cls = type(s).__name__
            for side, p in ports(s):
                k = (id(s), int(p.get_index()))
                if (side,) + k in names:
                    continue
                guess = None
                if side == "in" and k in src_of:
                    a = src_of[k]
                    guess = names.get(("out", id(a.get_system()), int(a.get_index())))
                elif side == "out" and k in sinks_of:
                    for b in sinks_of[k]:
                        guess = names.get(("in", id(b.get_system()), int(b.get_index())))
                        if guess:
                            break
                if guess is None and cls in SAME_SIGNAL_CLASSES:
                    guess = names.get(("out" if side == "in" else "in", id(s), 0))
                if guess is None and cls == "Demultiplexer" and side == "in":
                    parts = [names.get(("out", id(s), j)) for j in range(s.num_output_ports())]
                    if all(parts):
                        guess = "[" + ", ".join(parts) + "]"
                if guess is None and cls == "Multiplexer" and side == "out":
                    parts = [names.get(("in", id(s), j)) for j in range(s.num_input_ports())]
                    if all(parts):
                        guess = "[" + ", ".join(parts) + "]"
                if guess:
                    names[(side,) + k] = guess
    return systems, edges, names


# --- drawing ------------------------------------------------------------------------------

def _node_id(system) -> str:
    return re.sub(r"\W", "_", system.get_name())


def _format_period(t: float) -> str:
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if t >= scale * 0.999:
            return f"{t / scale:.4g} {unit}"
    return f"{t:.3g} s"


def rate_of(system) -> tuple[str, str]:
    """(kind, text): continuous / discrete / mixed / static and a short description.

    Parameters
    ----------
    system : System
        A Drake system.
    """
    nc = system.num_continuous_states()
    groups = system.num_discrete_state_groups()
    period = None
    try:
        attr = system.GetUniquePeriodicDiscreteUpdateAttribute()
        period = None if attr is None else attr.period_sec()
    except (RuntimeError, SystemExit):
        period = None
    parts = []
    if nc:
        parts.append(f"continuous, {nc} states")
    if period is not None:
        parts.append(f"every {_format_period(period)}")
    elif groups:
        parts.append("several rates")
    if nc and (groups or period):
        kind = "mixed"
    elif nc:
        kind = "continuous"
    elif groups or period:
        kind = "mixed" if period is None else "discrete"
    else:
        kind = "static"
    return kind, "; ".join(parts) if parts else "no state"


def _port_label(name: str, size: int) -> str:
    unit = PORT_UNITS.get(name)
    text = name if unit is None else f"{name} [{unit}]"
    if size > 1:
        text += f" x{size}"
    return html.escape(text)


def _visible_ports(system, side, names, connected):
    """Ports to draw: every physically named one, and generic ones that are connected."""
    n = system.num_input_ports() if side == "in" else system.num_output_ports()
    out = []
    for i in range(n):
        port = system.get_input_port(i) if side == "in" else system.get_output_port(i)
        key = (side, id(system), i)
        if GENERIC_PORT.match(port.get_name()) and key not in connected:
            continue
        out.append((i, names.get(key, port.get_name()), port.size()))
    return out


def _node_label(system, names, connected) -> tuple[str, str]:
    kind, rate = rate_of(system)
    ins = _visible_ports(system, "in", names, connected)
    outs = _visible_ports(system, "out", names, connected)
    cls = type(system).__name__
    rows = [f'<TR><TD COLSPAN="2" BGCOLOR="{COLORS[kind]}"><B>{html.escape(_short_name(system))}'
            f'</B><BR/><FONT POINT-SIZE="9">{html.escape(cls)} | {html.escape(rate)}'
            f'</FONT></TD></TR>']
    for r in range(max(len(ins), len(outs), 1)):
        cells = []
        for side, lst, align in (("i", ins, "LEFT"), ("o", outs, "RIGHT")):
            if r < len(lst):
                i, name, size = lst[r]
                cells.append(f'<TD PORT="{side}{i}" ALIGN="{align}">{_port_label(name, size)}</TD>')
            else:
                cells.append('<TD BORDER="0"></TD>')
        rows.append("<TR>" + "".join(cells) + "</TR>")
    table = ('<<TABLE BORDER="0" CELLBORDER="1" CELLSPACING="0" CELLPADDING="3">'
             + "".join(rows) + "</TABLE>>")
    return table, kind


def diagram_to_dot(diagram, title: str, rankdir: str = "LR") -> pydot.Dot:
    """The graphviz graph of one Drake Diagram, one box per kept subsystem; ``rankdir`` "LR"
    (signals flow left to right) or "TB" (top to bottom: a closed loop then reads as a loop,
    its feedback path beside the forward one).

    Parameters
    ----------
    diagram : Diagram
        The Drake diagram.
    title : str
        The graph's title.
    rankdir : str
        ``"LR"`` (left to right) or ``"TB"`` (top to bottom).
    """
    systems, edges, names = resolve_port_names(diagram)
    connected = set()
    for a, b in edges:
        connected.add(("out", id(a.get_system()), int(a.get_index())))
        connected.add(("in", id(b.get_system()), int(b.get_index())))
    _, _, exported_in, exported_out = _port_maps(diagram)
    connected |= {("in",) + k for k in exported_in} | {("out",) + k for k in exported_out}
    graph = pydot.Dot(_node_id(diagram), graph_type="digraph", rankdir=rankdir,
                      label=html.escape(title), labelloc="t", fontsize="14",
                      fontname="Helvetica", nodesep="0.3", ranksep="0.6")
    graph.set_node_defaults(shape="plaintext", fontname="Helvetica", fontsize="10")
    graph.set_edge_defaults(fontname="Helvetica", fontsize="9", arrowsize="0.7")
    clusters = {}
    for s in systems:
        label, _ = _node_label(s, names, connected)
        group, _, _ = s.get_name().rpartition(GROUP_SEPARATOR)
        if group and group not in clusters:
            clusters[group] = pydot.Cluster(_node_id_str(group), label=html.escape(group),
                                            style="rounded", color="#888888", fontsize="12",
                                            fontname="Helvetica")
            graph.add_subgraph(clusters[group])
        (clusters[group] if group else graph).add_node(pydot.Node(_node_id(s), label=label))
    index = {id(s): k for k, s in enumerate(systems)}

    def sort_key(edge):
        a, b = edge
        return (index[id(b.get_system())], int(b.get_index()))

    for a, b in sorted(edges, key=sort_key):
        graph.add_edge(pydot.Edge(f"{_node_id(a.get_system())}:o{int(a.get_index())}:e",
                                  f"{_node_id(b.get_system())}:i{int(b.get_index())}:w"))
    for k in range(diagram.num_input_ports()):
        port = diagram.get_input_port(k)
        nid = f"input_{_node_id_str(port.get_name())}"
        graph.add_node(pydot.Node(nid, shape="cds", style="filled", fillcolor="#ffffff",
                                  label=_port_label(port.get_name(), port.size())))
        for sys, idx in diagram.GetInputPortLocators(port.get_index()):
            graph.add_edge(pydot.Edge(nid, f"{_node_id(sys)}:i{int(idx)}:w"))
    for k in range(diagram.num_output_ports()):
        port = diagram.get_output_port(k)
        nid = f"output_{_node_id_str(port.get_name())}"
        graph.add_node(pydot.Node(nid, shape="cds", style="filled", fillcolor="#ffffff",
                                  label=_port_label(port.get_name(), port.size())))
        sys, idx = diagram.get_output_port_locator(port.get_index())
        graph.add_edge(pydot.Edge(f"{_node_id(sys)}:o{int(idx)}:e", nid))
    return graph


def _node_id_str(name: str) -> str:
    return re.sub(r"\W", "_", name)


# --- the model's diagrams -----------------------------------------------------------------

def _position_loop():
    from drake_lvdt.config import LoopConfig
    from drake_lvdt.loop import build_loop

    return build_loop(LoopConfig()).diagram, ("position loop (drake_lvdt.loop.build_loop, "
                                              "default LoopConfig: acquisition chain, frame "
                                              "front end)"), "TB"


def _redundant_loop():
    from drake_lvdt.config_io import configure
    from drake_lvdt.loop import build_loop

    cfg = configure(redundancy__channels=2, acquisition__monitors__sum_band=0.2)
    return build_loop(cfg).diagram, ("position loop with duplex sensing (redundancy.channels "
                                     "= 2: two acquisition chains, consolidator)"), "TB"


def _acquisition(front_end: str):
    def build():
        from drake_lvdt.acquisition import make_acquisition_chain
        from drake_lvdt.config import AcquisitionConfig
        from drake_lvdt.frontends import FRONT_ENDS

        d = make_acquisition_chain(AcquisitionConfig(front_end=FRONT_ENDS.default(front_end)))
        what = ("continuous reference front end: LVDT, filter and range converter as "
                "continuous states, 1 MSPS sample-and-hold" if front_end == "continuous" else
                "frame front end (default): the same circuit propagated exactly per 2 ms frame")
        return d, f"acquisition chain, {what}", "LR"
    return build


def _actuator(first_stage: str):
    def build():
        from drake_lvdt.actuator.servo_actuator import make_servo_actuator

        d = make_servo_actuator(first_stage=first_stage)
        what = {"continuous": "one 7-state SymbolicVectorSystem (the reference)",
                "exact": "first stage solved in closed form between 2 ms current updates "
                         "(the loop's default), hydraulics continuous",
                "tustin": "the dissertation's Tustin first stage (1e-5 s) driving the "
                          "hydraulics"}[first_stage]
        return d, f"servo-actuator, {what}", "LR"
    return build


DIAGRAMS = {
    "position_loop": _position_loop,
    "position_loop_duplex": _redundant_loop,
    "acquisition_chain": _acquisition("continuous"),
    "acquisition_chain_frame": _acquisition("frame"),
    "servo_actuator": _actuator("continuous"),
    "servo_actuator_exact": _actuator("exact"),
    "servo_actuator_tustin": _actuator("tustin"),
}


def dot_graphs() -> dict[str, pydot.Dot]:
    """{name: graph} for every diagram of ``DIAGRAMS``."""
    out = {}
    for name, build in DIAGRAMS.items():
        diagram, title, rankdir = build()
        out[name] = diagram_to_dot(diagram, title, rankdir)
    return out


def dot_sources() -> dict[str, str]:
    """{name: dot text} for every diagram of ``DIAGRAMS`` (no rendering, no ``dot`` needed)."""
    return {name: graph.to_string() for name, graph in dot_graphs().items()}


def write_diagrams(out_dir, render: bool = True, formats=("svg", "png")) -> list[Path]:
    """Write ``<name>.dot`` (and, with ``render``, ``<name>.svg``/``.png``) for each diagram.

    Parameters
    ----------
    out_dir : str or Path
        The folder (created if missing).
    render : bool
        Also render each graph with graphviz's ``dot``.
    formats : tuple of str
        The formats rendered.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, graph in dot_graphs().items():
        path = out_dir / f"{name}.dot"
        path.write_text(graph.to_string())
        written.append(path)
        if render:
            for fmt in formats:
                target = out_dir / f"{name}.{fmt}"
                graph.write(str(target), format=fmt)
                written.append(target)
    return written


# --- the command --------------------------------------------------------------------------

class Diagram(Study, name="diagram",
              help="block diagrams (.dot, .svg, .png) of the model"):
    """Graphviz .dot (and .svg/.png) of the loop, the acquisition chain and the actuator."""

    def add_arguments(self, p) -> None:
        """Add the options ``--out`` and ``--no-render``.

        Parameters
        ----------
        p : argparse.ArgumentParser
            The command's parser.
        """
        p.add_argument("--out", default="diagrams", help="output folder")
        p.add_argument("--no-render", action="store_true",
                       help="write the .dot files only (no graphviz needed)")

    def run(self, args) -> int:
        import shutil

        render = not args.no_render
        if render and shutil.which("dot") is None:
            raise ParameterError("--no-render", False, "is needed: graphviz 'dot' was not found "
                                 "(apt-get install graphviz), or pass --no-render for the .dot "
                                 "files only")
        out = writable_dir("--out", args.out)
        for path in write_diagrams(out, render=render):
            print(path)
        return 0
