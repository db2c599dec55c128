"""The omni base's tasks: its eight movement primitives."""
