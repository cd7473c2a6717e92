"""Linear analysis of the position loop: trim and linearisation of the actuator
(``linearize``), the sampled-data loop model (``sampled_data``), the dynamic stiffness
(``stiffness``) and plain state-space data for other tools (``export``). The study that runs
them, ``drake-lvdt analyze``, and its validation against the nonlinear hybrid simulation are
in ``studies`` (``frequency_analysis``, ``hybrid_frequency_response``).

See ``docs/frequency_analysis.md`` for the method and the results.
"""
