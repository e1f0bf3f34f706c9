"""How close synthetic frames are to real ones: the statistics of ``mrsim data realism``.

:mod:`.stats` (plain functions on grey uint8 images), :mod:`.selection` (which frames: spread,
static, moving), :mod:`.measure` (all statistics of one sequence), :mod:`.report` (synthetic
against real: table, ``realism.json`` / ``.csv``) and :mod:`.figure` (``realism.png``).
cv2, scipy and matplotlib are imported inside functions.
"""

from mrsim.data.realism.measure import STATISTICS, SourceSamples, Statistic, measure_sequence
from mrsim.data.realism.report import RealismReport, Row, build_report, table_text, write_report

__all__ = ["STATISTICS", "RealismReport", "Row", "SourceSamples", "Statistic", "build_report",
           "measure_sequence", "table_text", "write_report"]
