"""Tools on top of the physics: the valve flow bench, the damper dyno, frequency
responses and the ``ces-valve`` / ``ces-damper`` command lines.

They import :mod:`ces_env.physics`, :mod:`ces_env.metrics` and :mod:`ces_env.common`;
nothing imports them except the command lines and tests.
"""
