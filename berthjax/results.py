"""The result schema every run shares (``berthjax run``, ``berthjax demo``, the Python API): the
common result.json fields, each present in every result and null where a run cannot produce it
(never a fake 0), and the JSON cleaning (non-finite numbers → null)."""

from __future__ import annotations

import math

__all__ = ["RESULT_FIELDS", "json_clean", "result_json"]

RESULT_FIELDS = ("status", "collided", "min_clearance_m", "duration_s", "cross_track_rms_m", "cross_track_max_m",
                 "max_heading_deviation_deg", "berth_position_error_m", "berth_heading_error_deg", "time_to_berth_s",
                 "turning_radius_m", "max_lateral_speed_near_berth_m_s")


def json_clean(obj):
    """A JSON-ready copy of ``obj``: tuples become lists, non-finite floats become null."""
    if isinstance(obj, dict):
        return {k: json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def result_json(metrics: dict) -> dict:
    """The common result.json fields (:data:`RESULT_FIELDS` first, null where this run cannot produce
    them), then every other metric of ``metrics``, JSON-cleaned."""
    base = dict.fromkeys(RESULT_FIELDS)
    base.update(metrics)
    return json_clean(base)
