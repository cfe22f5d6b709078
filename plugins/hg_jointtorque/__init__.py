"""Built-in wrench source `joint-torque`: the flange wrench estimated from joint torques."""
