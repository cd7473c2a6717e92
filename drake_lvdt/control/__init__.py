"""Controllers and surface-command profiles, as variants.

``CONTROLLERS`` holds the subclasses of ``controller.Controller`` (one module each),
``COMMANDS`` those of ``command.Command`` (the profiles of ``command`` and ``turbulence``).
"""

from drake_lvdt.control.command import COMMANDS, Command
from drake_lvdt.control.controller import CONTROLLERS, Controller

__all__ = ["CONTROLLERS", "Controller", "COMMANDS", "Command", "add_controller"]


def add_controller(builder, cfg, prefix: str) -> dict:
    """The blocks of ``cfg.controller`` for the loop ``cfg`` (a ``config.LoopConfig``): its
    ``add_in_loop``, at the loop's flight condition (``Controller.at_condition``). Returns
    its ports.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the blocks are added to.
    cfg : LoopConfig
        The loop: its controller, actuator (flight condition, current limit) and seed.
    prefix : str
        Prefix of the blocks' names.
    """
    law = cfg.controller.at_condition(cfg.actuator.condition)
    return law.add_in_loop(builder, prefix, cfg.actuator.current_limit_ma, cfg.actuator,
                           cfg.simulation.seed)
