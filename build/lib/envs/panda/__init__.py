"""The Franka Emika Panda arm's tasks: reach, with obstacle scenes."""
