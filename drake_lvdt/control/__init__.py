"""Controllers and surface-command profiles, as registry entries.

``CONTROLLERS``: an entry provides ``linear_model(params) -> (A, B, C, D)``, its discrete law
at ``params.period_s`` (``discrete_law``: inputs rod command [in], measured rod [in], load
pressure [psi], saturation excess [mA]; output servo current [mA]), which the sampled-data
analysis uses, and ``add(builder, params, prefix, current_limit_ma) -> ports`` (inputs
``rod_position_command``, ``measured_rod_position`` and, if it reads it, ``load_pressure``;
output ``servo_current``, held between samples), usually ``discrete_law.add_discrete_law`` of
that same law.

An entry may also provide ``add_in_loop(builder, params, prefix, current_limit_ma, actuator,
seed)`` (used by the loop instead of ``add``: a controller with its own pressure transducers
needs the actuator's pressures and the run's seed; its ports then include the input
``chamber_pressures``), ``io(params, rod_in)`` (its ``analysis.sampled_data.LoopIo``: sampling
instant, transducers, analog law) and ``held_output=False`` (its current changes between
samples: it needs a first stage that takes any current) and ``at_condition(params,
condition)`` (the law at a flight condition: one that reads the air data; ``at_condition``
below applies it wherever a law meets a loop or a linearised plant).

``COMMANDS``: an entry provides ``surface_deg(t, params)`` (the profile as a function of time;
``None`` for ``external``: the loop takes the command from an input port).
"""

from drake_lvdt.registry import Registry

CONTROLLERS = Registry("controller", requires=("add", "linear_model"))
COMMANDS = Registry("command", requires=("surface_deg",))

from drake_lvdt.control import pid, notch, pressure_feedback, command, turbulence  # noqa: E402,F401  (they register the entries)
from drake_lvdt.control import degraded, dpf_analog, dpf_digital  # noqa: E402,F401
from drake_lvdt.control import dpf_scheduled  # noqa: E402,F401


def at_condition(params, condition):
    """The controller ``params`` as it runs at the flight condition ``condition``
    (an ``actuator.aero.FlightCondition``): its entry's ``at_condition`` (a law that reads
    the air data, e.g. a gain schedule), else ``params`` as they are."""
    fn = CONTROLLERS.of(params).functions.get("at_condition")
    return params if fn is None else fn(params, condition)


def add_controller(builder, cfg, prefix: str) -> dict:
    """The blocks of ``cfg.controller`` for the loop ``cfg`` (a ``config.LoopConfig``): its
    entry's ``add_in_loop`` if it has one, else ``add``. Returns its ports."""
    entry = CONTROLLERS.of(cfg.controller)
    params = at_condition(cfg.controller, cfg.actuator.condition)
    in_loop = entry.functions.get("add_in_loop")
    if in_loop is not None:
        return in_loop(builder, params, prefix, cfg.actuator.current_limit_ma,
                       cfg.actuator, cfg.simulation.seed)
    return entry.add(builder, params, prefix, cfg.actuator.current_limit_ma)
