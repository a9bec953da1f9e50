"""Design methods: every one returns a :class:`~lmispr.design.result.DesignResult`.

* :mod:`~lmispr.design.result`: ``DesignResult``, ``NotApplicable`` and ``make_result``
  (the certification of every design);
* :mod:`~lmispr.design.lqg`: the unconstrained H2 optimum (the lower bound);
* :mod:`~lmispr.design.sqp`: the paper's parameterizations optimised by SQP;
* :mod:`~lmispr.design.convex_ritz`: fixed-pole Ritz designs as convex programs.

The subpackages are imported explicitly (``from lmispr.design.sqp import design_ritz``).
"""

__all__: list[str] = []
