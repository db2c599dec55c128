"""Kinematics and collision geometry shared by the environments and the planners."""
