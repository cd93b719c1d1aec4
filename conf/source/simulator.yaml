# Measurements from the simulator (dynamics + sensor + dropout groups).
name: simulator
