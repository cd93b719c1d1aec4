"""The simulator: the meat cut, the gripper plan, the scenario driver, the sensors, data loss,
the posture controller and the closed loop. Produces streams (Truth, Measurements); imports
no filter."""
