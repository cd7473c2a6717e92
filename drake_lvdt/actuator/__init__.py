"""The electro-hydraulic servo-actuator and its surface: the first stage, the hydraulics,
the kinematics, the aerodynamic hinge load and the actuator-level failures."""
