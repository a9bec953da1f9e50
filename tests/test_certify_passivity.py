"""python-control's passivity examples (control/tests/passivity_test.py), with our semantics.

python-control's ``ispassive`` tests non-strict passivity with an LMI and counts
a solver's "unknown" status as passive; here ``certify_pr`` is the non-strict
counterpart and ``certify_spr`` the strict one. On every example our PR verdict
agrees with ``ispassive``; the SPR verdict is stricter (A must be Hurwitz,
the Hermitian part positive at every frequency, and the limit conditions).
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from control import passivity

from lmispr.certify import Verdict, certify_pr, certify_spr, frequency_sweep

from test_certify_corpus import assert_certified

A_d = np.array([[-2, 0], [0, 0]])
A = np.array([[-3, 0], [0, -2]])
B = np.array([[0], [1]])
C = np.array([[-1, 2]])
D = np.array([[1.5]])
A_ct = np.array([[0, 1], [-2, -2]])

try:
    import cvxopt  # noqa: F401
    HAVE_CVXOPT = True
except ImportError:       # pragma: no cover
    HAVE_CVXOPT = False


#: (name, system matrices, expected SPR, expected PR = python-control's ispassive)
EXAMPLES = [
    ("ctime", (A_ct, B, C, D), True, True),
    ("ctime -D", (A_ct, B, C, -D), False, False),
    ("D = 0 (hidden stable mode)", (A, B, C, D * 0), True, True),
    ("integrator", (A_d, B, C, D), False, True),
    ("static through hidden modes", (A, B * 0, C * 0, D), True, True),
    ("A = 0", (A * 0, B, C, D), False, True),
    ("all zero", (A * 0, B * 0, C * 0, D * 0), False, True),
]


@pytest.mark.parametrize("name, mats, spr, pr", EXAMPLES, ids=[e[0] for e in EXAMPLES])
def test_python_control_examples(name, mats, spr, pr):
    sys = control.ss(*mats)
    c_spr = certify_spr(sys)
    c_pr = certify_pr(sys)
    if spr:
        assert_certified(c_spr)
    else:
        assert c_spr.verdict is Verdict.REFUTED and c_spr.verify()
    if pr:
        assert_certified(c_pr, strict=False)
    else:
        assert c_pr.verdict is Verdict.REFUTED and c_pr.verify()
    for method in ("lmi",):
        assert certify_spr(sys, method=method).verdict is c_spr.verdict
        assert certify_pr(sys, method=method).verdict is c_pr.verdict
    if HAVE_CVXOPT:
        assert bool(passivity.ispassive(sys)) == pr


def test_transfer_functions():
    assert certify_spr(control.tf([1], [1, 2])).is_spr
    c = certify_spr(control.tf([1], [1, -2]))
    assert c.verdict is Verdict.REFUTED and c.reason == "not_hurwitz"
    assert certify_pr(control.tf([1], [1, -2])).reason == "unstable"


def test_discrete_time_and_dimension_errors():
    sys = control.ss(A_ct, B, C, D)
    sysd = control.sample_system(sys, 1, method="bilinear")     # passive for ispassive: PR here too
    assert certify_pr(sysd).verdict is Verdict.CERTIFIED
    with pytest.raises(ValueError, match="square"):
        certify_pr(control.ss(A_ct, B, np.array([[-1, 2], [0, 1]]), np.array([[1.5], [1]])))


def test_input_feedforward_index():
    """The IFP index of tf([1, 1, 5, 0.1], [1, 2, 3, 4]) is min_w Re g(jw) for this stable SISO g.

    python-control computes it by an SDP; here the refined frequency sweep gives it, and
    certify_pr confirms both sides of the boundary with a margin far smaller than the
    1e-6 used by python-control's own test.
    """
    sys = control.tf([1, 1, 5, 0.1], [1, 2, 3, 4])
    sw = frequency_sweep(sys)
    nu = sw.min_lambda / 2.0                       # here at w = 0: g(0) = 0.1 / 4
    if HAVE_CVXOPT:
        np.testing.assert_allclose(nu, passivity.get_input_ff_index(sys), atol=1e-5)
    assert certify_spr(control.parallel(sys, -nu + 1e-7)).is_spr
    above = certify_pr(control.parallel(sys, -nu + 1e-9))
    assert above.verdict is Verdict.CERTIFIED and above.verify()
    below = certify_pr(control.parallel(sys, -nu - 1e-6))
    assert below.verdict is Verdict.REFUTED and below.verify()
    assert abs(below.evidence["omega"] - sw.omega_min_lambda) < 1e-2 * max(1.0, sw.omega_min_lambda)
    assert certify_spr(control.parallel(sys, -nu)).verdict is Verdict.REFUTED


def test_output_feedback_index():
    """Positive feedback by the OFP index keeps the loop (non-strictly) passive; more does not."""
    sys = control.tf([1, 1, 5, 0.1], [1, 2, 3, 4])
    # for a SISO g with Re g >= 0 the OFP index is min_w Re(1/g(jw)): the IFP index of 1/g
    inv = control.tf([1, 2, 3, 4], [1, 1, 5, 0.1])
    rho = frequency_sweep(inv).min_lambda / 2.0
    if HAVE_CVXOPT:
        np.testing.assert_allclose(rho, passivity.get_output_fb_index(sys), atol=1e-4)
    assert certify_pr(control.feedback(sys, rho - 1e-6, sign=1)).verdict is Verdict.CERTIFIED
    assert certify_pr(control.feedback(sys, rho + 1e-4, sign=1)).verdict is Verdict.REFUTED
