"""berthjax.metrics: a mission's reported numbers from its final state, the same alone and in a batch."""

import math
from types import SimpleNamespace

import numpy as np

from berthjax import mission as M
from berthjax.metrics import final_metrics


def _states():
    """Three finished missions: berthed (DP on), collided in transit (never in DP, never near the
    berth), diverged (non-finite pose), in open water with nothing to clear (10⁶ m padding)."""
    f32 = lambda *v: np.asarray(v, np.float32)  # noqa: E731
    m = SimpleNamespace(
        status=np.asarray([M.BERTHED, M.COLLIDED, M.DIVERGED], np.int32), n_follow=np.asarray([100, 40, 0], np.int32),
        dp_on=np.asarray([True, False, True]), max_heading_dev=f32(0.01, 0.0, 0.2), t_end=f32(900.0, 120.0, -1.0),
        min_clearance=f32(35.0, -0.5, 1e6), sum_e2=f32(400.0, 1600.0, 0.0), max_abs_e=f32(3.0, 12.0, 0.0),
        t_berth=f32(850.0, -1.0, -1.0), max_v_near_berth=f32(0.07, -1.0, -1.0), sailed=f32(3000.0, 400.0, 10.0), traffic=None)
    eta = np.asarray([[103.0, 204.0, 0.5], [0.0, 0.0, 3.0], [np.nan, 0.0, 0.0]], np.float32)
    x = SimpleNamespace(eta=eta)
    return m, x


def test_final_metrics_values_and_what_a_mission_cannot_produce_is_nan():
    m, x = _states()
    f = final_metrics(m, x, np.asarray([100.0, 200.0, 0.5 - 2 * math.pi], np.float32), 294.0, 5400.0)
    assert list(f["status"]) == [M.BERTHED, M.COLLIDED, M.DIVERGED] and list(f["collided"]) == [False, True, False]
    assert f["berth_position_error_m"][0] == 5.0 and f["berth_heading_error_deg"][0] < 1e-4  # ψ compared modulo 2π
    assert np.isnan(f["berth_position_error_m"][2]) and np.isnan(f["berth_heading_error_deg"][2])
    assert f["min_clearance_m"][1] == np.float32(-0.5) and np.isnan(f["min_clearance_m"][2])
    assert f["cross_track_rms_m"][0] == 2.0 and f["cross_track_rms_m"][1] == math.sqrt(1600.0 / 40) and np.isnan(f["cross_track_rms_m"][2])
    assert np.isnan(f["max_heading_deviation_deg"][1]) and np.isclose(f["max_heading_deviation_deg"][0], math.degrees(0.01))
    assert np.isclose(f["max_bow_stern_offset_m"][2], 147.0 * math.sin(np.float32(0.2)))
    assert f["time_to_berth_s"][0] == 850.0 and np.isnan(f["time_to_berth_s"][1])
    assert f["duration_s"][2] == 5400.0 and f["duration_s"][1] == 120.0
    assert np.isclose(f["max_lateral_speed_near_berth_m_s"][0], 0.07) and np.isnan(f["max_lateral_speed_near_berth_m_s"][1])
    assert "min_cpa_m" not in f


def test_one_mission_scores_as_it_does_in_a_batch():
    m, x = _states()
    b = np.asarray([100.0, 200.0, 0.4], np.float32)
    batch = final_metrics(m, x, b, 294.0, 5400.0)
    for i in range(3):
        one = final_metrics(SimpleNamespace(**{k: (None if v is None else v[i]) for k, v in vars(m).items()}),
                            SimpleNamespace(eta=x.eta[i]), b, 294.0, 5400.0)
        for k, v in one.items():
            assert np.shape(v) == () and (v == batch[k][i] or (np.isnan(v) and np.isnan(batch[k][i]))), (k, i)
