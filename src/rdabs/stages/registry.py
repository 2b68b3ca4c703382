"""The registry of pipeline stages, as the stage runners see it.

The table itself is :data:`rdabs.stage_table.STAGES` (one table: this module re-exports it), kept
below :mod:`rdabs.store` and :mod:`rdabs.provenance`, which read it without importing the runners.
"""

from __future__ import annotations

from rdabs.stage_table import STAGES, PipelineStage, stage

__all__ = ["STAGES", "PipelineStage", "stage"]
