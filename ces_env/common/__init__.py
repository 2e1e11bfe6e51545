"""Foundation helpers shared by every layer: argument validation, YAML reading, result
files (one output-directory guard, atomic writers), the command lines' exit statuses.

May import numpy and the standard library only; nothing of the physics, the
environment, the tools or Gymnasium.
"""
