"""Model-based monitoring of the servo loop (analytical redundancy): the actuator model the
monitor runs (``actuator_model``), its decision tests (``decision``), the Drake system
(``monitor``), the sensor surrogate of the healthy campaign (``surrogate``) and the wiring
into the loop with the failure cases of ``actuator.failures`` (``splice``)."""
