"""Assertions for users' test suites: an SPR or PR certificate, or an AssertionError that says why not.

Each helper certifies (or takes) a certificate, re-checks its witness with
:meth:`lmispr.Certificate.verify` (an independent numpy computation), and
returns the certificate so that a test can go on to check its margins::

    from lmispr.testing import assert_spr

    def test_my_controller_is_spr():
        cert = assert_spr((Ac, Bc, Cc))
        assert cert.margins["P_min_eig_rel"] > 1e-6

The message of a failed assertion holds the verdict, the reason and the
evidence (the witness frequency, the offending eigenvalue, ...).
"""

from __future__ import annotations

from typing import Any

from .certify import Certificate, Verdict, certify_pr, certify_spr

__all__ = ["assert_certified", "assert_pr", "assert_spr"]


def _describe(cert: Certificate) -> str:
    ev = ", ".join(f"{k}={v!r}" for k, v in sorted(cert.evidence.items()) if k != "reason")
    kind = "SPR" if cert.strict else "PR"
    return (f"{kind} verdict {cert.verdict.value!r}, reason {cert.reason!r} (method {cert.method}, solver "
            f"{cert.solver.get('name')!r}, n = {cert.system.nstates}); evidence: {ev or 'none'}")


def assert_certified(certificate: Certificate) -> Certificate:
    """Assert that a certificate is CERTIFIED and that its witness passes the independent re-check.

    Parameters
    ----------
    certificate : Certificate
        From :func:`lmispr.certify_spr`, :func:`lmispr.certify_pr`, a
        ``DesignResult.certificate`` or :meth:`Certificate.from_dict`.

    Returns
    -------
    Certificate
        The same certificate.

    Raises
    ------
    AssertionError
        If the verdict is not CERTIFIED or :meth:`Certificate.verify`
        fails; the message holds the verdict, the reason and the evidence.
    TypeError
        If ``certificate`` is not a :class:`Certificate`.

    Examples
    --------
    >>> import lmispr
    >>> assert_certified(lmispr.certify_spr(([[-1.0]], [[1.0]], [[1.0]]))).verdict.value
    'certified'
    >>> assert_certified(lmispr.certify_spr(([[1.0]], [[1.0]], [[1.0]])))
    Traceback (most recent call last):
    ...
    AssertionError: not certified: SPR verdict 'refuted', reason 'not_hurwitz' ...
    """
    if not isinstance(certificate, Certificate):
        raise TypeError(f"certificate must be a lmispr.Certificate, found {type(certificate).__name__}")
    if certificate.verdict is not Verdict.CERTIFIED:
        raise AssertionError(f"not certified: {_describe(certificate)}")
    if not certificate.verify():
        raise AssertionError(f"the certificate failed its independent re-check (Certificate.verify): "
                             f"{_describe(certificate)}; margins: {certificate.margins}")
    return certificate


def assert_spr(sys: Any, **tolerances: Any) -> Certificate:
    """Assert that ``sys`` is strictly positive real, with a checked KYP certificate.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, tuple or DesignResult
        Anything :func:`lmispr.certify_spr` accepts; a ``DesignResult`` (or
        any object with ``Ac, Bc, Cc``) means its controller ``(Ac, Bc, Cc)``.
    **tolerances
        Keywords of :func:`lmispr.certify_spr` (``tol``, ``hurwitz_tol``,
        ``method``, ``solver``, ...).

    Returns
    -------
    Certificate
        The CERTIFIED certificate (its ``P``, ``margins``, ``evidence``).

    Raises
    ------
    AssertionError
        When the system is refuted or the result is inconclusive; the
        message holds the verdict, the reason and the evidence.

    Examples
    --------
    >>> import control
    >>> cert = assert_spr(control.tf([1, 1], [1, 2, 5]))
    >>> bool(cert.margins["P_min_eig_rel"] > 0)
    True
    >>> assert_spr(control.tf([1, 3], [1, 2, 5]))
    Traceback (most recent call last):
    ...
    AssertionError: not certified: SPR verdict 'refuted', reason 'high_frequency_condition' ...omega=16.0...
    """
    return assert_certified(certify_spr(_as_system(sys), **tolerances))


def assert_pr(sys: Any, **tolerances: Any) -> Certificate:
    """Assert that ``sys`` is positive real (passive), with a checked certificate.

    Arguments as in :func:`assert_spr`, with :func:`lmispr.certify_pr`.

    Examples
    --------
    >>> import control
    >>> assert_pr(control.tf([1, 0], [1, 0.2, 1])).verdict.value      # PR, not SPR (a zero at s = 0)
    'certified'
    """
    return assert_certified(certify_pr(_as_system(sys), **tolerances))


def _as_system(sys: Any) -> Any:
    if all(hasattr(sys, k) for k in ("Ac", "Bc", "Cc")):
        return (sys.Ac, sys.Bc, sys.Cc)
    return sys
