"""Studies the report adds beside the dissertation's tables.

* ``demodulator_noise_study``: the three demodulators alone, on synthetic frames of known
  amplitude with white noise of known rms (open loop, Section 5.1's first suggestion): bias and
  spread of the position, next to the Cramer-Rao bound of the synchronous estimator.
* ``first_stage_comparison``: the ideal-sensor step with the continuous EHSV first stage and
  with the dissertation's Tustin-discretised one (Figs. 3.42-3.43).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_lvdt.plots import save, subplots

NOISE_CODES = (0.0, 20.0, 50.0, 100.0, 150.0)


def demodulator_noise_study(figures_dir: Path | None = None, n_frames: int = 300) -> dict:
    from drake_lvdt.studies.demod_figures import cramer_rao_position_std_in, plot_noise_sweep
    from drake_lvdt.studies.synthetic_frames import noise_sweep

    result = noise_sweep(NOISE_CODES, position_in=2.5, n_frames=n_frames, seed=0)
    crb = cramer_rao_position_std_in(result)
    model = {}
    for i, algo in enumerate(result.algorithms):
        model[algo] = {f"{s:g}_codes": {"bias_mil": 1e3 * float(result.bias_in[i, j]),
                                        "std_mil": 1e3 * float(result.std_in[i, j])}
                       for j, s in enumerate(result.noise_rms_codes)}
    model["cramer_rao_std_mil"] = {f"{s:g}_codes": 1e3 * float(c)
                                   for s, c in zip(result.noise_rms_codes, crb)}
    figures = []
    if figures_dir is not None:
        plot_noise_sweep(result, Path(figures_dir) / "fig_demod_noise_sweep.png")
        figures.append("fig_demod_noise_sweep.png")
    return {"model": model, "dissertation": {}, "figures": figures,
            "notes": ("Open-loop demodulator study on synthetic frames (not in the dissertation): "
                      f"rod at 2.5 in, 1200-sample window, {n_frames} frames per level, "
                      f"{result.noise_model}. Bias and spread in mil (1e-3 in). The synchronous "
                      "estimator is unbiased and sits on its Cramer-Rao bound; Peak Detector's "
                      "bias grows fastest (it reads the maxima of the noise).")}


def first_stage_comparison(figures_dir: Path) -> list[str]:
    from drake_lvdt.config_io import replace_path
    from drake_lvdt.loop import LoopConfig, simulate

    runs = {fs: simulate(replace_path(LoopConfig(acquisition=None), "first_stage", fs))
            for fs in ("continuous", "tustin")}
    fig, axes = subplots(2, 2, figsize=(12, 7), sharex=True)
    for fs, r in runs.items():
        style = dict(lw=1.2, ls="-" if fs == "continuous" else "--", label=fs)
        axes[0, 0].plot(r.t, r.surface_deg, **style)
        axes[0, 1].plot(r.t[1:], np.diff(r.surface_deg) / np.diff(r.t), **style)
        axes[1, 0].plot(r.t, r.servo_current_ma, **style)
        axes[1, 1].plot(r.t, r.rod_in, **style)
    labels = (("surface [deg]", "surface rate [deg/s]"), ("EHSV current [mA]", "piston [in]"))
    for (i, j), ax in np.ndenumerate(axes):
        ax.set_ylabel(labels[i][j])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    dev = np.max(np.abs(runs["continuous"].surface_deg - runs["tustin"].surface_deg))
    fig.suptitle("Figs. 3.42-3.43 counterpart: continuous vs Tustin (1e-5 s) EHSV first stage; "
                 f"max surface difference {dev:.2g} deg")
    name = "fig_3_42_first_stage_continuous_vs_tustin.png"
    save(fig, Path(figures_dir) / name)
    return [name]


def frame_figures(figures_dir: Path, rod_in: float = 2.5, noise_vrms: float = 0.060) -> list[str]:
    """Figs. 4.5-4.9 counterparts from one frame of the Drake acquisition chain at a fixed
    rod position: sampled codes, rectified signal with the threshold, peaks and crossings."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

    from drake_lvdt.acquisition import make_acquisition_chain
    from drake_lvdt.adc.converter import AdcParams
    from drake_lvdt.config import AcquisitionConfig
    from drake_lvdt.demod.frame import rectify
    from drake_lvdt.demod.peak_detector import PeakDetector
    from drake_lvdt.demod.zero_crossings import zero_crossings
    from drake_lvdt.sensor.noise import NoiseParams

    # Table 3.7's converters (gain 2 LSB, offset -0.8 LSB), one INL table each
    cfg = AcquisitionConfig(noise=NoiseParams(noise_vrms),
                            adc=(AdcParams(), AdcParams(inl_seed=2018)))
    builder = DiagramBuilder()
    chain = builder.AddSystem(make_acquisition_chain(cfg))
    for port, value in (("rod_position", rod_in), ("rod_velocity", 0.0)):
        src = builder.AddSystem(ConstantVectorSource([value]))
        builder.Connect(src.get_output_port(), chain.GetInputPort(port))
    log = LogVectorOutput(chain.GetOutputPort("frame_codes"), builder, 2e-3)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.0101)
    codes = log.FindLog(simulator.get_context()).data()[:, -1].reshape(2, -1)
    window = cfg.schedule.window_slice(0)
    codes = codes[:, window]
    t_us = np.arange(codes.shape[1]) * cfg.schedule.sample_period_s * 1e6
    spec = cfg.frame_spec()
    offset = spec.offset_code
    p = PeakDetector()
    names = []

    def finish(fig, name):
        save(fig, Path(figures_dir) / name)
        names.append(name)

    fig, ax = subplots(figsize=(9, 3.8))
    for k, label in enumerate(("channel A (ADC 1)", "channel B (ADC 2)")):
        ax.plot(t_us, codes[k], lw=0.9, label=label)
    ax.axhline(offset, color="k", ls=":", label=f"digital offset {offset:.1f} codes")
    ax.set(xlabel="time in the channel-0 window [us]", ylabel="ADC code",
           title=f"Fig. 4.5 counterpart: one frame's samples, rod at {rod_in} in, "
                 f"{noise_vrms * 1e3:.0f} mVrms noise")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    finish(fig, "fig_4_5_sampled_frame.png")

    rect = [rectify(c, offset) for c in codes]
    fig, ax = subplots(figsize=(9, 3.8))
    for k, label in enumerate(("A", "B")):
        ax.plot(t_us, rect[k], lw=0.9, label=f"|channel {label} - offset|")
    ax.axhline(p.zero_cross_threshold_codes, color="r", label="zero-crossing threshold Z_xt")
    ax.set(xlabel="time [us]", ylabel="rectified [codes]",
           title="Fig. 4.6 counterpart: rectified signal (eq. 4.8)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    finish(fig, "fig_4_6_rectified.png")

    fig, axes = subplots(2, 1, figsize=(9, 6), sharex=True)
    for k, ax in enumerate(axes):
        zc = zero_crossings(rect[k], p.zero_cross_threshold_codes, p.count(spec),
                            p.merge_gap_samples(spec))
        ax.plot(t_us, rect[k], lw=0.9, color=f"C{k}")
        edges = np.concatenate([[0], np.ceil(zc).astype(int), [rect[k].size]])
        for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
            if b - a < 3:
                continue
            j = a + int(np.argmax(rect[k][a:b]))
            complete = 0 < i < len(edges) - 2
            ax.plot(t_us[j], rect[k][j], "o" if complete else "x",
                    color="g" if complete else "r")
        for c in zc:
            ax.axvline(c, color="k", lw=0.6, ls="--")
        ax.set_ylabel(f"|ch {'AB'[k]} - offset|")
        ax.grid(alpha=0.3)
    axes[0].set_title("Figs. 4.7-4.9 counterpart: zero crossings (dashed),\npeaks of complete "
                      "half-waves (o), discarded incomplete half-waves (x)", fontsize=10)
    axes[1].set_xlabel("time [us]")
    finish(fig, "fig_4_8_peaks_and_crossings.png")
    return names
