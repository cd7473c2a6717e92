"""Analog front ends: the two formulations of LVDT + noise + filter + range converter + the
ADCs' sample-and-hold, subclasses of ``front_end.FrontEnd`` registered in ``FRONT_ENDS``."""

from drake_lvdt.frontends.front_end import FRONT_ENDS, FrontEnd

__all__ = ["FRONT_ENDS", "FrontEnd"]
