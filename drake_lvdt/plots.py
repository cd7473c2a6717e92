"""Figures of closed-loop runs, and the figure helper every module uses.

Figures are matplotlib ``Figure`` objects (no pyplot state, no backend switching at import:
nothing needs a display); colours and labels come from the registries.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from drake_lvdt.demod import DEMODULATORS

IDEAL_COLOR = "k"


def subplots(*args, figsize=None, layout=None, **kwargs):
    """(figure, axes) like ``pyplot.subplots``, without pyplot (``layout``: matplotlib's
    layout engine, e.g. "constrained" for figures with a shared colour bar).

    Parameters
    ----------
    args : int
        Rows and columns of the grid, as ``pyplot.subplots`` takes them.
    figsize : tuple of float or None
        Width and height, inches; None: matplotlib's default.
    layout : str or None
        Matplotlib's layout engine ("constrained", ...); None: none (``save`` lays the figure out
        tightly).
    kwargs : object
        ``Figure.subplots``' other arguments (``sharex``, ...).
    """
    fig = Figure(figsize=figsize, layout=layout)
    return fig, fig.subplots(*args, **kwargs)


def save(fig, path, dpi: int = 120) -> Path:
    """Lay out and write ``fig`` (the folder must exist or is created).

    Parameters
    ----------
    fig : Figure
        The figure.
    path : str or Path
        The file; its suffix is the format.
    dpi : int
        Resolution, dots per inch.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    return path


def sensor_style(cfg) -> tuple[str, str]:
    """(label, colour) of a run's sensor: the ideal sensor, or its demodulator's entry.

    Parameters
    ----------
    cfg : LoopConfig
        The run's configuration.
    """
    if cfg.acquisition is None:
        return "ideal sensor", IDEAL_COLOR
    entry = DEMODULATORS.of(cfg.acquisition.demod)
    return entry.label, entry.color


def run_parts(cfg) -> dict:
    """What tells one run from another, part by part (for titles and legends).

    Parameters
    ----------
    cfg : LoopConfig
        The run's configuration.
    """
    from drake_lvdt.actuator.aero import name_of
    from drake_lvdt.control import CONTROLLERS

    condition = cfg.actuator.condition
    parts = {"sensor": sensor_style(cfg)[0],
             "controller": CONTROLLERS.of(cfg.controller).label,
             "condition": name_of(condition) or f"{condition.q_pa:.0f} Pa",
             "seed": f"seed {cfg.simulation.seed}"}
    if cfg.acquisition is not None:
        dec = getattr(cfg.acquisition.demod, "decimation", 1)
        if dec != 1:
            parts["sensor"] += f" 1/{dec}"
        parts["noise"] = f"chain noise {cfg.acquisition.noise.rms_v:.3g} Vrms"
    return parts


def shared_and_own(configs) -> tuple[str, list[str]]:
    """(what every run shares, joined; each run's own parts, joined): a legend names only
    what differs, the title the rest.

    Parameters
    ----------
    configs : sequence of LoopConfig
        The runs' configurations, in the legend's order.
    """
    parts = [run_parts(c) for c in configs]
    keys = list(dict.fromkeys(k for p in parts for k in p))
    # shared: every run that has the part has the same one (the ideal sensor has no noise)
    shared = [k for k in keys if len({p[k] for p in parts if k in p}) == 1]
    if len(parts) > 1 and "sensor" in shared:
        shared.remove("sensor")                    # a legend always names the sensor
    first = {k: next(p[k] for p in parts if k in p) for k in shared}
    common = ", ".join(first[k] for k in shared)
    own = [", ".join(p[k] for k in keys if k not in shared and k in p) for p in parts]
    return common, own


def _step_target(command):
    """(final target, step size) of a step-like command [deg], or None."""
    from drake_lvdt.control.command import StepCommand, TrimStepCommand

    if isinstance(command, StepCommand):
        return command.amplitude_deg, command.amplitude_deg
    if isinstance(command, TrimStepCommand):
        return command.trim_deg + command.amplitude_deg, command.amplitude_deg
    return None


def command_text(command) -> str:
    """A command profile in words, with its numbers: ``doublet, 30 deg, 0.5 s hold``.

    Parameters
    ----------
    command : Command
        A command profile (a variant of ``COMMANDS``).
    """
    import dataclasses

    from drake_lvdt.control import COMMANDS

    units = (("_deg_per_s", "deg/s"), ("_deg", "deg"), ("_hz", "Hz"), ("_s", "s"))
    words = []
    for f in dataclasses.fields(command):
        for suffix, unit in units:
            if f.name.endswith(suffix):
                words.append(f"{f.name[:-len(suffix)].replace('_', ' ')} "
                             f"{getattr(command, f.name):g} {unit}")
                break
    return ", ".join([COMMANDS.of(command).label] + words)


def plot_steps(results, path: Path, title: str | None = None):
    """Surface angle, a second panel and servo current of one or more runs. The second panel
    zooms on the settling of a step (+-3 % of the step about its target, from the step on)
    or, for a profile without a steady target (ramp, sine, doublet), shows the tracking
    error. The title says what all runs share, the legend (beside the axes, off the
    traces) what each run is.

    Parameters
    ----------
    results : sequence of LoopResult
        The runs; the first one's command is drawn.
    path : Path
        The figure's file.
    title : str | None
        The title's first line; None: the command in words.
    """
    common, own = shared_and_own([r.config for r in results])
    fig, axes = subplots(3, 1, figsize=(11, 9), sharex=True, layout="constrained")
    cmd = results[0]
    target = _step_target(cmd.config.command)
    for r, label in zip(results, own):
        color = sensor_style(r.config)[1]
        kw = dict(color=color, lw=1.2, label=label or "surface")
        axes[0].plot(r.t, r.surface_deg, **kw)
        if target is None:
            axes[1].plot(r.t, r.surface_deg - r.command_deg, color=color, lw=1.0)
        else:
            axes[1].plot(r.t, r.surface_deg, color=color, lw=1.2)
        axes[2].plot(r.t, r.servo_current_ma, color=color, lw=1.0)
    axes[0].plot(cmd.t, cmd.command_deg, "k--", lw=0.8, label="command")
    axes[0].set_ylabel("surface [deg]")
    if target is None:
        axes[1].set_ylabel("surface - command [deg]")
        axes[1].set_title("tracking error", fontsize=9)
    else:
        value, step = target
        band = 0.03 * abs(step)
        axes[1].plot(cmd.t, cmd.command_deg, "k--", lw=0.8)
        axes[1].axhspan(value - band / 3, value + band / 3, color="0.85", zorder=0,
                        label="command +- 1 % of the step")
        axes[1].set_ylim(value - band, value + band)
        axes[1].set_ylabel("surface [deg]")
        axes[1].set_title(f"zoom on the settling: {value:g} deg +- 3 % of the step",
                          fontsize=9)
    if title is None:
        title = f"surface response to a {command_text(cmd.config.command)}"
    axes[0].set_title(f"{title}\n{common}" if common else title, fontsize=10)
    axes[2].set_ylabel("servo current [mA]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    more = axes[1].get_legend_handles_labels()
    fig.legend(handles + more[0], labels + more[1], loc="outside right upper", fontsize=8)
    save(fig, path)
