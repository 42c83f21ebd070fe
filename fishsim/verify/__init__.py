"""Independent verification of the model: the checks behind ``fishsim verify`` and the tests.

* :mod:`fishsim.verify.references`: the independent sides of each comparison (MuJoCo, closed
  forms, the simulated frequency response, Lighthill's 1960 thrust), shared with ``tests/``;
* :mod:`fishsim.verify.checks`: each check as a function returning a :class:`CheckResult`
  (reference, measured error, tolerance, pass / fail / skip) and :func:`run_checks`;
* :mod:`fishsim.verify.report`: the Markdown report with its figures.
"""

from fishsim.verify.checks import CHECKS, run_checks
from fishsim.verify.report import CheckResult, write_report

__all__ = ["CHECKS", "CheckResult", "run_checks", "write_report"]
