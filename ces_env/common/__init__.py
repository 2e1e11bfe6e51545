"""Foundation helpers shared by every layer: argument validation, YAML reading, files.

May import numpy and the standard library only; nothing of the physics, the
environment, the tools or Gymnasium.
"""
