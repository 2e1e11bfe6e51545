"""The physics: CES valve, triple-tube damper, quarter car and the compiled core.

``valve`` (parameters, compiled kernel, Python model), ``tables`` (valve lift tables),
``integrator`` (compiled Rosenbrock integrator), ``damper``, ``car``, ``layout`` (every
packed vector of the compiled core, declared once) and ``system`` (the coupled car +
damper + valve model for N cars, three fidelities).  Equations cite
``shared/docs/physics.md``.  May import :mod:`ces_env.common` and :mod:`ces_env.roads`;
never the environment, the tools or Gymnasium.
"""
