"""Formulations of the EHSV first stage, one module each, subclasses of
``formulation.FirstStage`` registered in ``FIRST_STAGES``."""

from drake_lvdt.actuator.first_stage.formulation import FIRST_STAGES, FirstStage

__all__ = ["FIRST_STAGES", "FirstStage"]
