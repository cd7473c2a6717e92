"""The acquisition chain in open loop: its frames of codes for a prescribed rod motion.

``chain_codes`` runs ``make_acquisition_chain`` (the real front end, filter, range converter,
ADCs with their errors, and the noise of the configuration) with the rod driven by a constant
or a trajectory instead of the loop, and returns each frame's channel-0 windows of both
converters, the codes the demodulator would read. Frame k is read at t_k = k T and holds the
window that starts at t_{k-1}; ``window_times`` gives the window's sample instants, so the
true rod position over the window is known. The studies demodulate the same frames with
every estimator offline (``frame.demodulate``).

``static_codes`` is the batch entry point of the Monte Carlo and the demodulator studies:
the same codes as ``chain_codes`` for a rod at rest, for many positions (each with its
seed) at once, from the frame front end's computation without a Drake simulation
(``frontends.frame_front_end.FrameCircuit`` and ``adc.sampler.frame_codes``; one circuit, so the
transitions each position needs are computed once). ``tests/test_demod_study.py`` checks
that the two agree bit for bit. ``saturation_warning`` uses it to warn when the configured
noise makes the converters clip.
"""

from __future__ import annotations

import sys

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_lvdt.acquisition import make_acquisition_chain
from drake_lvdt.validation import ParameterError, check_int_at_least

START_UP_FRAMES = 1        # the first frame starts from rest: dropped


def chain_codes(acq, rod, frames: int, seed: int = 0):
    """(codes (frames, 2, window), read times t_k [s]) of the chain ``acq`` (an
    ``AcquisitionConfig``) with the rod at ``rod``: a position [in] or a
    ``PiecewisePolynomial`` of it (its derivative drives the core velocity).

    Parameters
    ----------
    acq : AcquisitionConfig
        The chain.
    rod : float or PiecewisePolynomial
        The rod position, in: a constant, or a trajectory of it over time.
    frames : int
        Frames read after the start-up frame (at least 1).
    seed : int
        The run's seed (the noise streams).
    """
    check_int_at_least("frames", frames, 1)
    builder = DiagramBuilder()
    chain = builder.AddSystem(make_acquisition_chain(acq, seed))
    if isinstance(rod, PiecewisePolynomial):
        x = builder.AddSystem(TrajectorySource(rod))
        v = builder.AddSystem(TrajectorySource(rod.derivative(1)))
    else:
        x = builder.AddSystem(ConstantVectorSource([float(rod)]))
        v = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(x.get_output_port(), chain.GetInputPort("rod_position"))
    builder.Connect(v.get_output_port(), chain.GetInputPort("rod_velocity"))
    sim = Simulator(builder.Build())
    sim.Initialize()
    window = acq.schedule.window_slice(0)
    n = acq.schedule.samples_per_frame
    period = acq.frame_period_s
    codes, times = [], []
    for k in range(1 + START_UP_FRAMES, frames + 1 + START_UP_FRAMES):
        sim.AdvanceTo(k * period)
        c = chain.GetOutputPort("frame_codes").Eval(chain.GetMyContextFromRoot(
            sim.get_context()))
        codes.append([c[window], c[n + window.start:n + window.stop]])
        times.append(k * period)
    return np.array(codes, dtype=float), np.array(times)


def static_codes(acq, positions_in, frames: int, seeds) -> np.ndarray:
    """Codes (positions, frames, 2, window) of the chain ``acq`` (frame front end) with the
    rod at rest at each of ``positions_in`` [in], position p with seed ``seeds[p]``: frame k
    (k = 1 .. frames, after the start-up frame) as ``chain_codes`` reads it at
    t = (k + 1) T.

    Parameters
    ----------
    acq : AcquisitionConfig
        The chain (its front end must be the frame front end).
    positions_in : sequence of float
        Rod positions at rest, in.
    frames : int
        Frames per position after the start-up frame (at least 1).
    seeds : sequence of int
        One seed per position.
    """
    from drake_lvdt.adc.sampler import frame_codes
    from drake_lvdt.frontends import FRONT_ENDS
    from drake_lvdt.frontends.frame_front_end import FrameCircuit

    check_int_at_least("frames", frames, 1)
    if FRONT_ENDS.name_of(acq.front_end) != "frame":
        raise ParameterError("acquisition.front_end", FRONT_ENDS.name_of(acq.front_end),
                             "is invalid for static_codes: it runs the frame front end "
                             "(use chain_codes)")
    circuit = FrameCircuit.from_config(acq)
    window = acq.schedule.window_slice(0)
    out = np.empty((len(positions_in), frames, 2, window.stop - window.start))
    for p, (rod, seed) in enumerate(zip(positions_in, seeds)):
        held_frames = circuit.rest_frames(rod / acq.lvdt.stroke_in, frames + START_UP_FRAMES,
                                          seed)
        for k, held in enumerate(held_frames):
            if k >= START_UP_FRAMES:
                c = frame_codes(held, acq.adc, seed, k, window.stop)   # up to its end
                out[p, k - START_UP_FRAMES] = c.reshape(2, -1)[:, window]
    return out


def estimator_chains(acq, estimators: dict) -> list:
    """[(acquisition, {name: params})] for the estimators {name: params}: the digital ones
    read the same codes, those of ``acq``'s chain; an analog one (``demod.analog``) is part
    of the front end, so it reads its own chain's, ``acq`` with it as the demodulator.

    Parameters
    ----------
    acq : AcquisitionConfig
        The chain the digital estimators read.
    estimators : dict
        {name: demodulator instance}.
    """
    from dataclasses import replace

    from drake_lvdt.demod import is_analog

    digital = {n: p for n, p in estimators.items() if not is_analog(n)}
    return ([(acq, digital)] if digital else []) + [
        (replace(acq, demod=p), {n: p}) for n, p in estimators.items() if is_analog(n)]


def estimates_at_rest(acq, positions_in, frames: int, seeds, estimators: dict) -> dict:
    """{name: positions [in] (positions, frames)} of the estimators {name: params} with the
    rod at rest at each of ``positions_in`` (seeds as ``static_codes``); a tracking
    estimator starts each position locked on it.

    Parameters
    ----------
    acq : AcquisitionConfig
        The chain.
    positions_in : sequence of float
        Rod positions at rest, in.
    frames : int
        Frames per position after the start-up frame.
    seeds : sequence of int
        One seed per position (as ``static_codes``).
    estimators : dict
        {name: demodulator instance}.
    """
    from drake_lvdt.demod.frame import demodulate_frames

    out = {}
    for chain, names in estimator_chains(acq, estimators):
        codes = static_codes(chain, positions_in, frames, seeds)
        spec = chain.frame_spec()
        for name, params in names.items():
            out[name] = np.array([demodulate_frames(c, spec, params, chain.frame_period_s, x)
                                  for c, x in zip(codes, positions_in)])
    return {n: out[n] for n in estimators}


def window_times(acq, read_time_s: float) -> np.ndarray:
    """Sample instants of the channel-0 window read at ``read_time_s`` (it started a frame
    earlier).

    Parameters
    ----------
    acq : AcquisitionConfig
        The chain (its schedule and sample rate).
    read_time_s : float
        The instant the window is read.
    """
    window = acq.schedule.window_slice(0)
    start = read_time_s - acq.frame_period_s
    return start + np.arange(window.start, window.stop) / acq.adc[0].sample_rate_hz


def saturation_warning(cfg, frames: int = 3) -> float:
    """Warn (stderr) when the configured noise makes the converters clip: the fraction of
    samples at code 0 or full scale over ``frames`` open-loop frames at full stroke (the
    frame front end's chain; 0 below the dissertation's largest noise, 1.12 Vrms, which
    clips none). Returns the fraction.

    Parameters
    ----------
    cfg : LoopConfig
        The loop (its acquisition chain, its stroke and its seed).
    frames : int
        Open-loop frames converted with the rod at its stroke end.
    """
    acq = cfg.acquisition
    if acq is None or acq.noise.rms_v <= 1.12 or acq.front_end.name != "frame":
        return 0.0
    codes = static_codes(acq, [cfg.actuator.kinematics.stroke_in], frames, [cfg.simulation.seed])
    clipped = float(np.mean((codes <= 0) | (codes >= acq.adc[0].max_code)))
    if clipped > 0.0:
        print(f"warning: acquisition.noise.rms_v = {acq.noise.rms_v:g} Vrms clips "
              f"{100 * clipped:.3g} % of the converters' samples (open loop, rod at its "
              f"stroke end, {frames} frames): the demodulators see a saturated signal",
              file=sys.stderr)
    return clipped
