"""The cross-channel monitor and the reconfiguration logic, frame by frame (pure numpy).

Once per control frame :func:`monitor_step` takes each channel's value (its demodulated
position) and its own monitors' status (``demod.monitors.STATUS_FIELDS``), the flight phase
and an arbiter's verdict, and returns the consolidated value and the new state. The rules,
in order:

1. **The channels' own monitors.** A channel whose own logic has passivated it is isolated
   (latched). A channel whose frame its own monitors flag (hold, or any bit) is not used in
   this frame; in flight it is used again once its own logic returns to normal (a lightning
   transient costs no redundancy), on the ground it is isolated at once (a flagged channel
   on the ground is a maintenance finding: the aircraft is not dispatched on it).
2. **The cross-channel comparison** among the channels left, against ``threshold_in`` (the
   largest healthy disagreement, ``redundancy.thresholds``):

   * three: the mid value is the consolidated value (mid-value select); a channel farther
     than the threshold from it is not used (the other two are averaged) and, after
     ``confirm_frames`` consecutive frames, isolated;
   * two: the mean; farther apart than the threshold, the consolidated value is held (the
     disagreement is not yet confirmed); after ``confirm_frames`` frames the disagreement is
     confirmed and, since neither channel's own monitors isolate it, arbitrated: (a) the
     arbiter's verdict (the ``arbiter_verdict`` input: [valid, trust of channel 1 .. N],
     trust 0 = failed), if it names exactly one of the two; (b) else the channel whose own
     monitors have flagged anything since power-up (their latched bits), if exactly one has;
     (c) else the actuator is passivated (zero servo current, as the simplex loop's monitors
     do), in either phase of flight: with two channels that disagree and nothing to tell
     which is right, holding the surface is the safe action;
   * one: it is used as it is (nothing to compare with).
3. **No usable channel**: the consolidated value is held for up to ``max_hold_frames``
   frames (a common transient, e.g. lightning on every harness), then the actuator is
   passivated; with every channel isolated, at once.
4. **Bumpless reconfiguration.** Healthy channels differ by their parts (offsets and gains
   of a few hundredths of an inch): losing one of two would move the mean by half their
   difference. So each channel in use is *equalized*: a correction e_c, integrated with the
   time constant ``equalization_s`` towards the channel's difference from the consolidated
   value while two or more channels are in use (frozen otherwise), limited to half the
   threshold, is subtracted from it before consolidation; the channels' mean is unchanged
   by it (their corrections sum to zero), and the channel that remains after a fault
   carries the consolidated value on. The comparison of rule 2 uses the raw values, so the
   correction cannot hide a fault. What step is left when the set of channels used changes
   (noise, a correction that has not caught up during a manoeuvre) is faded out linearly
   over ``fade_s`` if it is within the threshold; a larger step is taken at once (the last
   value was the faulty channel's).

The state is a float vector (:data:`STATE_FIELDS`, then per channel :data:`CHANNEL_FIELDS`),
the Drake system's discrete state and its ``redundancy_status`` output.
"""

from __future__ import annotations

import numpy as np

from drake_lvdt.demod.monitors import NORMAL, PASSIVATED, STATUS_FIELDS

#: Global part of the state.
STATE_FIELDS = ("mode", "channels_in_use", "output", "fade", "fade_step", "held_frames",
                "disagree_frames", "passivation_s", "cause", "used_mask")
#: Per channel, after the global part.
CHANNEL_FIELDS = ("isolated_s", "excluded_s", "exceed_frames", "isolation_cause",
                  "equalization")
#: Modes: every channel in use, fewer (control continues), output held, passivated.
ALL_IN_USE, DEGRADED, HELD, PASSIVATED_MODE = 0, 1, 2, 3
MODE_NAMES = {ALL_IN_USE: "all_in_use", DEGRADED: "degraded", HELD: "held",
              PASSIVATED_MODE: "passivated"}
#: Why a channel was isolated (``isolation_cause``) or the actuator passivated (``cause``).
OWN_MONITOR, CROSS_CHANNEL, ARBITER, OWN_HISTORY, GROUND_POLICY = 1, 2, 3, 4, 5
NO_CHANNEL, UNISOLABLE = 6, 7
CAUSE_NAMES = {0: "none", OWN_MONITOR: "own_monitor", CROSS_CHANNEL: "cross_channel",
               ARBITER: "arbiter", OWN_HISTORY: "own_history", GROUND_POLICY: "ground_policy",
               NO_CHANNEL: "no_channel_left", UNISOLABLE: "unisolable_disagreement"}
GROUND, FLIGHT = 0.0, 1.0
_MODE, _BITS, _LATCHED = (STATUS_FIELDS.index(k) for k in ("mode", "bits", "latched_bits"))


def state_size(channels: int) -> int:
    """The length of the state of ``channels`` channels.

    Parameters
    ----------
    channels : int
        Number of channels, N.
    """
    return len(STATE_FIELDS) + len(CHANNEL_FIELDS) * channels


def initial_state(channels: int, value: float = 0.0) -> np.ndarray:
    """Every channel in use, nothing isolated, the consolidated value ``value``.

    Parameters
    ----------
    channels : int
        Number of channels, N.
    value : float
        The consolidated value, in the value's unit.
    """
    s = np.zeros(state_size(channels))
    s[STATE_FIELDS.index("output")] = value
    s[STATE_FIELDS.index("passivation_s")] = -1.0
    s[STATE_FIELDS.index("used_mask")] = float(2 ** channels - 1)
    for c in range(channels):
        s[_at(c, "isolated_s")] = -1.0
        s[_at(c, "excluded_s")] = -1.0
    return s


def _at(channel: int, field: str) -> int:
    return len(STATE_FIELDS) + len(CHANNEL_FIELDS) * channel + CHANNEL_FIELDS.index(field)


def channel_field(state: np.ndarray, field: str) -> np.ndarray:
    """One per-channel field of ``state`` for every channel.

    Parameters
    ----------
    state : np.ndarray
        The state (:data:`STATE_FIELDS`, then :data:`CHANNEL_FIELDS` per channel).
    field : str
        One of :data:`CHANNEL_FIELDS`.
    """
    n = (len(state) - len(STATE_FIELDS)) // len(CHANNEL_FIELDS)
    return np.array([state[_at(c, field)] for c in range(n)])


def field(state: np.ndarray, name: str) -> float:
    """One global field of ``state``.

    Parameters
    ----------
    state : np.ndarray
        The state (:data:`STATE_FIELDS`, then :data:`CHANNEL_FIELDS` per channel).
    name : str
        One of :data:`STATE_FIELDS`.
    """
    return float(state[STATE_FIELDS.index(name)])


def consolidate(values) -> float:
    """The consolidated value of the channels in use: mid-value select of three, the mean of
    two, one as it is.

    Parameters
    ----------
    values : array_like
        The values of the channels in use, 1 to 3.
    """
    v = np.asarray(values, dtype=float)
    if v.size == 3:
        return float(np.median(v))
    if v.size in (1, 2):
        return float(np.mean(v))
    raise ValueError(f"consolidate needs 1 to 3 values, got {v.size}")


class MonitorStep:
    """:func:`monitor_step`'s fixed arguments: ``threshold`` [the value's unit],
    ``confirm_frames``, ``fade_frames``, ``max_hold_frames`` and ``equalization_gain`` (the
    frame period over the equalization's time constant; 0: none).

    Parameters
    ----------
    threshold : float
        The cross-channel threshold, in the value's unit.
    confirm_frames : int
        Consecutive frames beyond the threshold that confirm a disagreement.
    fade_frames : int
        Frames over which a reconfiguration's step fades out (at least 1 is used).
    max_hold_frames : int
        Frames the value may be held with no usable channel before passivation.
    equalization_gain : float
        The frame period over the equalization's time constant; 0: no equalization.
    """

    def __init__(self, threshold: float, confirm_frames: int, fade_frames: int,
                 max_hold_frames: int, equalization_gain: float = 0.0):
        self.threshold, self.confirm = float(threshold), int(confirm_frames)
        self.fade_frames, self.max_hold = max(int(fade_frames), 1), int(max_hold_frames)
        self.gain = float(equalization_gain)

    def __call__(self, state, values, statuses, t, phase=FLIGHT, verdict=None):
        return monitor_step(state, values, statuses, t, phase, verdict, self)


def monitor_step(state, values, statuses, t: float, phase: float, verdict, p: MonitorStep):
    """One frame at time ``t``: (new state, consolidated value, servo enable 0/1).

    ``values`` (N,), ``statuses`` (N, len(STATUS_FIELDS)) the channels' own status,
    ``phase`` GROUND or FLIGHT, ``verdict`` None or [valid, trust_1 .. trust_N].

    Parameters
    ----------
    state : array_like
        The state (:data:`STATE_FIELDS`, then :data:`CHANNEL_FIELDS` per channel).
    values : array_like
        The channels' values, N.
    statuses : array_like
        The channels' own status, N x len(``STATUS_FIELDS``).
    t : float
        The frame's time, s.
    phase : float
        ``GROUND`` or ``FLIGHT``.
    verdict : array_like or None
        The arbiter's [valid, trust_1 .. trust_N] (trust 0: failed); None: no verdict.
    p : MonitorStep
        The rules' fixed arguments.
    """
    s = np.array(state, dtype=float)
    x = np.asarray(values, dtype=float)
    st = np.asarray(statuses, dtype=float).reshape(x.size, -1)
    n = x.size
    if s[STATE_FIELDS.index("mode")] == PASSIVATED_MODE:
        return s, field(s, "output"), 0.0
    candidates = []
    for c in range(n):
        if s[_at(c, "isolation_cause")] > 0:
            continue
        own_mode, own_bits = int(st[c, _MODE]), int(st[c, _BITS])
        flagged = own_mode != NORMAL or own_bits != 0 or not np.isfinite(x[c])
        if flagged and s[_at(c, "excluded_s")] < 0:
            s[_at(c, "excluded_s")] = t
        if own_mode == PASSIVATED:
            _isolate(s, c, t, OWN_MONITOR)
        elif flagged and phase == GROUND:
            _isolate(s, c, t, GROUND_POLICY)
        elif not flagged:
            candidates.append(c)
    use = _compare(s, x, st, candidates, t, verdict, p)
    if s[STATE_FIELDS.index("mode")] == PASSIVATED_MODE:
        return s, field(s, "output"), 0.0
    return _output(s, x, use, n, t, p)


def _isolate(s, c, t, cause):
    """Latch channel c out (its ``isolation_cause`` > 0 marks it)."""
    s[_at(c, "isolated_s")] = t
    s[_at(c, "isolation_cause")] = cause
    if s[_at(c, "excluded_s")] < 0:
        s[_at(c, "excluded_s")] = t


def _passivate(s, t, cause):
    s[STATE_FIELDS.index("mode")] = PASSIVATED_MODE
    s[STATE_FIELDS.index("passivation_s")] = t
    s[STATE_FIELDS.index("cause")] = cause
    s[STATE_FIELDS.index("channels_in_use")] = 0


def _compare(s, x, st, candidates, t, verdict, p: MonitorStep) -> list:
    """The channels used this frame, after the cross-channel comparison (rule 2)."""
    disagree = STATE_FIELDS.index("disagree_frames")
    if len(candidates) == 3:
        s[disagree] = 0
        mid = float(np.median(x[candidates]))
        use = []
        for c in candidates:
            out = abs(x[c] - mid) > p.threshold
            s[_at(c, "exceed_frames")] = s[_at(c, "exceed_frames")] + 1 if out else 0
            if out and s[_at(c, "exceed_frames")] >= p.confirm:
                _isolate(s, c, t, CROSS_CHANNEL)
            elif not out:
                use.append(c)
        return use
    for c in candidates:
        s[_at(c, "exceed_frames")] = 0
    if len(candidates) != 2:
        s[disagree] = 0
        return candidates
    a, b = candidates
    if abs(x[a] - x[b]) <= p.threshold:
        s[disagree] = 0
        return candidates
    s[disagree] += 1
    if s[disagree] < p.confirm:
        return []                      # not yet confirmed: hold
    s[disagree] = 0
    suspect = _arbitrate(st, candidates, verdict)
    if suspect is None:
        _passivate(s, t, UNISOLABLE)
        return []
    c, cause = suspect
    _isolate(s, c, t, cause)
    return [k for k in candidates if k != c]


def _arbitrate(st, pair, verdict):
    """(channel, cause) the rules (a) and (b) of the module docstring isolate, or None."""
    if verdict is not None and len(verdict) > max(pair) + 1 and verdict[0] > 0.5:
        failed = [c for c in pair if verdict[1 + c] < 0.5]
        if len(failed) == 1:
            return failed[0], ARBITER
    flagged = [c for c in pair if int(st[c, _LATCHED]) != 0]
    if len(flagged) == 1:
        return flagged[0], OWN_HISTORY
    return None


def _output(s, x, use, n, t, p: MonitorStep):
    """Rules 3 and 4: hold or consolidate, with the bumpless fade."""
    i = {k: STATE_FIELDS.index(k) for k in STATE_FIELDS}
    last = s[i["output"]]
    left = [c for c in range(n) if s[_at(c, "isolation_cause")] == 0]
    if not use:
        s[i["held_frames"]] += 1
        s[i["mode"]] = HELD
        s[i["channels_in_use"]] = 0
        s[i["used_mask"]] = 0.0
        if not left or s[i["held_frames"]] > p.max_hold:
            _passivate(s, t, NO_CHANNEL)
            return s, last, 0.0
        return s, last, 1.0
    s[i["held_frames"]] = 0
    e = np.array([s[_at(c, "equalization")] for c in use])
    raw = consolidate(x[use] - e)
    if len(use) >= 2 and p.gain > 0.0:
        limit = 0.5 * p.threshold
        for c, ec in zip(use, e):
            s[_at(c, "equalization")] = min(max(ec + p.gain * (x[c] - ec - raw), -limit),
                                            limit)
    mask = float(sum(2 ** c for c in use))
    if mask != s[i["used_mask"]]:
        jump = last - raw
        ok = abs(jump) <= p.threshold
        s[i["fade"]] = jump if ok else 0.0
        s[i["fade_step"]] = jump / p.fade_frames if ok else 0.0
    out = raw + s[i["fade"]]
    fade = s[i["fade"]] - s[i["fade_step"]]
    if fade * s[i["fade"]] <= 0.0:      # reached (or passed) zero
        fade, s[i["fade_step"]] = 0.0, 0.0
    s[i["fade"]] = fade
    s[i["output"]] = out
    s[i["used_mask"]] = mask
    s[i["channels_in_use"]] = len(use)
    s[i["mode"]] = ALL_IN_USE if len(use) == n else DEGRADED
    return s, out, 1.0
