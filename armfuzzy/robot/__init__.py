"""The robot: URDF checks, the Pinocchio model, named robots, payloads."""
