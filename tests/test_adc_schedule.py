"""ADC controller: the channel schedule of a 2 ms frame (Section 3.4, Figs. 3.32-3.33, eq. 3.38)."""

import numpy as np
import pytest

from drake_lvdt.adc.adc_controller import DEFAULT_WINDOWS, AdcController, AdcSchedule

N = 2000  # 2 ms at 1 MSPS


def _runs(channel):
    """(channel, length) of the consecutive runs of the per-sample channel table."""
    edges = np.flatnonzero(np.diff(channel)) + 1
    starts = np.r_[0, edges]
    lengths = np.diff(np.r_[starts, channel.size])
    return [(int(channel[s]), int(n)) for s, n in zip(starts, lengths)]


# ---------------------------------------------------------------------------- the table

def test_default_schedule_channel0_window_and_seven_dummies():
    s = AdcSchedule()
    assert s.samples_per_frame == N
    channel = s.channel_of_sample()
    assert channel.shape == (N,)
    runs = _runs(channel)
    # Channel 0 (the LVDT) for 1.2 ms = 1200 samples = 3.6 carrier periods, first.
    assert runs[0] == (0, 1200)
    assert s.window_slice(0) == slice(0, 1200)
    # Then 0.8 ms split into 7 dummy windows of 800 / 7 = 114.29 samples: 114 or 115 each,
    # channels 1..7 in order, filling the frame exactly.
    dummies = runs[1:]
    assert [c for c, _ in dummies] == list(range(1, 8))
    assert all(n in (114, 115) for _, n in dummies)
    assert sum(n for _, n in dummies) == 800
    # Rounded window edges (eq. 3.38, N = T_w / MST): cumulative error below half a sample.
    ideal_edges = 1200 + 800 / 7 * np.arange(1, 8)
    assert np.all(np.abs(np.cumsum([n for _, n in dummies]) + 1200 - ideal_edges) <= 0.5)
    for k in range(1, 8):
        assert s.window_slice(k).stop - s.window_slice(k).start in (114, 115)


def test_default_windows_fill_the_claw_period():
    assert sum(d for _, d in DEFAULT_WINDOWS) == pytest.approx(2e-3, rel=1e-12)
    assert len(DEFAULT_WINDOWS) == 8


def test_custom_schedule():
    s = AdcSchedule(windows=((0, 0.5e-3), (3, 1e-3), (0, 0.5e-3)))
    assert _runs(s.channel_of_sample()) == [(0, 500), (3, 1000), (0, 500)]
    assert s.window_slice(0) == slice(0, 500)       # the first window of the channel
    assert s.window_slice(3) == slice(500, 1500)
    with pytest.raises(ValueError, match="channel = 5 has no window"):
        s.window_slice(5)


# ------------------------------------------------------------------------- validation

@pytest.mark.parametrize("windows,total_ms", [
    (((0, 1.2e-3), (1, 0.7e-3)), "1.9"),
    (((0, 1.2e-3),) + tuple((k, 1e-4) for k in range(1, 8)), "1.9"),
    (((0, 2e-3), (1, 1e-6)), "2.001"),
])
def test_schedule_not_filling_2_ms_raises_with_the_sum(windows, total_ms):
    with pytest.raises(ValueError, match=rf"sum to {total_ms} ms.*2 ms"):
        AdcSchedule(windows=windows)


@pytest.mark.parametrize("channel", [8, -1, 12])
def test_channel_out_of_range_raises(channel):
    with pytest.raises(ValueError, match=rf"channel = {channel}.*outside \[0, 7\]"):
        AdcSchedule(windows=((0, 1e-3), (channel, 1e-3)))


def test_other_bad_schedules_raise():
    with pytest.raises(ValueError, match="channel = 1.0"):            # not an integer
        AdcSchedule(windows=((0, 1e-3), (1.0, 1e-3)))
    with pytest.raises(ValueError, match="duration"):
        AdcSchedule(windows=((0, 2.5e-3), (1, -0.5e-3)))
    with pytest.raises(ValueError, match="empty"):
        AdcSchedule(windows=())
    with pytest.raises(ValueError, match="outside \\[0, 3\\]"):       # fewer channels
        AdcSchedule(windows=((0, 1e-3), (4, 1e-3)), channels=4)
    with pytest.raises(ValueError, match="whole number of sample periods"):
        AdcSchedule(windows=((0, 2.0005e-3),), frame_period_s=2.0005e-3)
    with pytest.raises(ValueError, match="frame_period_s"):
        AdcSchedule(frame_period_s=0.0)


# ----------------------------------------------------------------- the Drake controller

def _outputs(ctrl, context, t):
    context.SetTime(t)
    return (ctrl.GetOutputPort("selected_channel").Eval(context)[0],
            ctrl.GetOutputPort("data_ready").Eval(context)[0])


def test_controller_outputs_at_chosen_times():
    ctrl = AdcController()
    ctx = ctrl.CreateDefaultContext()
    cases = [  # (t [s], selected channel, data ready)
        (0.0, 0, 0),              # start: channel 0, no frame completed yet
        (0.7e-6, 0, 0),           # still the first sample period of frame 0
        (1199e-6, 0, 0),          # last sample of the LVDT window
        (1200e-6, 1, 0),          # first dummy window
        (1313e-6, 1, 0), (1314e-6, 2, 0),
        (1428e-6, 2, 0), (1429e-6, 3, 0),
        (1885e-6, 6, 0), (1886e-6, 7, 0),
        (1999e-6, 7, 0),          # last sample of the frame
        (2e-3, 0, 1),             # frame 1 starts: frame 0 is ready
        (2e-3 + 0.5e-6, 0, 1),    # held for the sample period
        (2e-3 + 1e-6, 0, 0),
        (3.2e-3, 1, 0),
        (14000 * 1e-6, 0, 1),     # one ulp below 7 * 2e-3: still the frame start
        (7 * 2e-3, 0, 1),
        (1.0, 0, 1), (1.0 + 1e-6, 0, 0), (1.0 + 1.5e-3, 3, 0),
    ]
    for t, channel, ready in cases:
        assert _outputs(ctrl, ctx, t) == (channel, ready), t


def test_controller_matches_table_at_every_sample_instant():
    s = AdcSchedule()
    ctrl = AdcController(s)
    ctx = ctrl.CreateDefaultContext()
    table = s.channel_of_sample()
    j = np.arange(3 * N)
    got = np.array([_outputs(ctrl, ctx, k * 1e-6) for k in j])
    np.testing.assert_array_equal(got[:, 0], table[j % N])
    np.testing.assert_array_equal(np.flatnonzero(got[:, 1]), [N, 2 * N])


def test_controller_with_custom_schedule():
    s = AdcSchedule(windows=((2, 1e-3), (0, 1e-3)))
    ctrl = AdcController(s)
    ctx = ctrl.CreateDefaultContext()
    assert _outputs(ctrl, ctx, 0.5e-3) == (2, 0)
    assert _outputs(ctrl, ctx, 1.5e-3) == (0, 0)
    assert _outputs(ctrl, ctx, 4e-3) == (2, 1)       # data ready at the frame start
