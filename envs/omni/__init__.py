"""A three-wheeled omni-drive base (Festo Robotino 2 class) and its movement primitives."""

from pathlib import Path

MODEL_PATH = Path(__file__).with_name("omni.xml")
