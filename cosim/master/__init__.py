"""The co-simulation master: the plant and the actuator FMUs in lockstep."""
