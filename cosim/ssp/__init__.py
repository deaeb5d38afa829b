"""SSP 1.0 export of a scenario's system (the robot and the gait as FMUs beside the
actuator FMUs), and its import into the master."""
