"""Controllers and surface-command profiles, as registry entries.

``CONTROLLERS``: an entry provides ``linear_model(params) -> (A, B, C, D)``, its discrete law
at ``params.period_s`` (``discrete_law``: inputs rod command [in], measured rod [in], load
pressure [psi], saturation excess [mA]; output servo current [mA]), which the sampled-data
analysis uses, and ``add(builder, params, prefix, current_limit_ma) -> ports`` (inputs
``rod_position_command``, ``measured_rod_position`` and, if it reads it, ``load_pressure``;
output ``servo_current``, held between samples), usually ``discrete_law.add_discrete_law`` of
that same law.

``COMMANDS``: an entry provides ``surface_deg(t, params)`` (the profile as a function of time;
``None`` for ``external``: the loop takes the command from an input port).
"""

from drake_lvdt.registry import Registry

CONTROLLERS = Registry("controller", requires=("add", "linear_model"))
COMMANDS = Registry("command", requires=("surface_deg",))

from drake_lvdt.control import pid, notch, pressure_feedback, command, turbulence  # noqa: E402,F401  (they register the entries)
