"""The Franka Emika Panda arm."""

from pathlib import Path

MODEL_PATH = Path(__file__).with_name("panda.xml")
