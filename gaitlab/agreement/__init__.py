"""Agreement of gaitlab with a clinic's reference system: a concurrent-validity study.

``gaitlab agreement SESSION --reference REF --out DIR`` (or a pairs file for a study): the
same walks measured by the walker and by motion capture, Xsens, an instrumented walkway or the
simulator's truth, lined up in time and space, compared per parameter and side with the
statistics a validation study reports (docs/agreement.md).

Layers: :mod:`~gaitlab.agreement.measurements` (and :mod:`~gaitlab.agreement.walkway`) read
each system into one shape; :mod:`~gaitlab.agreement.align` lines the clocks and frames up;
:mod:`~gaitlab.agreement.stats` holds the statistics; :mod:`~gaitlab.agreement.study` matches
cycles and pools pairs; :mod:`~gaitlab.agreement.output` writes the tables and the report.
"""

from gaitlab.agreement.study import PairSpec, Study, read_pairs, run_study

__all__ = ["PairSpec", "Study", "read_pairs", "run_study"]
