"""Redundant position sensing: N acquisition channels on one rod, their consolidation, the
cross-channel monitor and the reconfiguration (``config``, ``consolidation``, ``monitor``,
``pressure``, ``thresholds``)."""
