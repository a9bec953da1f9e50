"""Designs from the literature, each returning a :class:`lmispr.DesignResult`.

``lqg`` (the H2 optimum, re-exported from :mod:`lmispr.design.lqg`), ``geromel_gapski``,
``shimomura_pullen``, ``dissipative_lqg``, ``static`` (first-order rate feedback) and
``published`` (the paper's Table 2 controllers). Import the modules explicitly.
"""

__all__: list[str] = []
