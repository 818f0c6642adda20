"""Figures (matplotlib imported lazily, non-interactive backend)."""

import numpy as np

from .io import atomic_path

#: Files `time_histories` writes into its folder, and `frequency_psds`.
TIME_HISTORY_FILES = ("wheel_rail_force.png", "wheelset_acceleration.png", "rail_acceleration.png")
FREQUENCY_PSD_FILES = ("psd.png",)


def pyplot():
    """matplotlib.pyplot with the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi=150):
    """Write ``fig`` as PNG to ``path`` atomically (no partial file on interruption) and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    pyplot().close(fig)


def hysteresis_loop(result, path):
    """Force-displacement loop of the SDOF study (paper Fig. 6b style), steady periods highlighted."""
    plt = pyplot()
    s = result.summary
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ax.plot(result.displacement_m * 1e3, result.element_force_N * 1e-3, color="0.8", lw=0.8, label="start-up")
    ax.plot(result.displacement_m[result.analysis] * 1e3, result.element_force_N[result.analysis] * 1e-3,
            color="C0", lw=1.2, label="steady loop")
    ax.set_xlabel("displacement (mm)")
    ax.set_ylabel("element force (kN)")
    ax.set_title(f"{s['frequency_hz']:g} Hz, friction {'on' if s['friction'] else 'off'}: "
                 f"K' = {s['storage_stiffness'] / 1e6:.1f} kN/mm, eta = {s['loss_factor']:.3f}", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def stiffness_sweep(element, summaries, path):
    """Storage stiffness and loss factor against frequency (paper Fig. 6c): simulated vs K*(omega)."""
    plt = pyplot()
    freq = np.array([p["frequency_hz"] for p in summaries])
    dense = np.geomspace(freq.min() / 2, freq.max() * 2, 300)
    k_star = np.ravel(element.zener.complex_stiffness(dense))
    fig, (ax_k, ax_eta) = plt.subplots(2, 1, sharex=True, figsize=(5.5, 6))
    ax_k.semilogx(dense, k_star.real / 1e6, color="k", lw=1, label="FD Zener K*(omega), Eq. 27")
    ax_k.semilogx(freq, [p["storage_stiffness"] / 1e6 for p in summaries], "o", color="C0",
                  label="time domain (GL), steady loop")
    ax_eta.semilogx(dense, k_star.imag / k_star.real, color="k", lw=1)
    ax_eta.semilogx(freq, [p["loss_factor"] for p in summaries], "o", color="C0")
    if any(p["friction"] for p in summaries):
        ax_k.semilogx(freq, [p["storage_stiffness_analytic"] / 1e6 for p in summaries], "x", color="C3",
                      label="Zener + equivalent-linearised Berg")
        ax_eta.semilogx(freq, [p["loss_factor_analytic"] for p in summaries], "x", color="C3")
    ax_k.set_ylabel("storage stiffness (kN/mm)")
    ax_eta.set_ylabel("loss factor (-)")
    ax_eta.set_xlabel("frequency (Hz)")
    ax_k.legend(fontsize=8)
    for ax in (ax_k, ax_eta):
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    save_figure(fig, path)


#: Points per history line above which a panel shows the min-max envelope per bin instead of every sample.
ENVELOPE_POINTS = 4000
#: PSD values below this fraction of a channel's largest are not drawn (the zeros beyond the excitation's
#: cut-off would stretch a log axis to round-off).
PSD_FLOOR = 1e-14


def frequency_psds(result, folder, title=""):
    """PSDs of wheel-rail force, bogie, wheelset and rail acceleration (paper Fig. 7 style, log-log), one PNG;
    the first channel of each output (wheelset 1 right, bogie 1)."""
    from pathlib import Path

    plt = pyplot()
    panels = [("wheel_rail_force", "wheel-rail force"), ("bogie_acc", "bogie acceleration"),
              ("wheelset_acc", "wheelset acceleration"), ("rail_acc", "rail acceleration")]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for ax, (name, label) in zip(axes.ravel(), panels):
        psd = np.asarray(result.psd[name][:, 0], dtype=float)
        ax.loglog(result.freq_hz, np.where(psd > PSD_FLOOR * psd.max(), psd, np.nan), lw=0.8)
        ax.set_title(f"{label} (first channel)", fontsize=9)
        ax.set_ylabel(f"PSD ({result.units[name]})", fontsize=8)
        ax.grid(alpha=0.3, which="both")
    for ax in axes[1]:
        ax.set_xlabel("frequency (Hz)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, Path(folder) / FREQUENCY_PSD_FILES[0])


def envelope(t, y, max_points=ENVELOPE_POINTS):
    """(t, low, high) of a history: every sample if there are at most ``max_points``, else the min and max per
    bin of ``len(t) // max_points`` samples (the bin's first time), so that peaks survive the thinning."""
    t, y = np.asarray(t), np.asarray(y)
    size = max(1, len(t) // max_points)
    if size == 1:
        return t, y, y
    n = len(t) // size * size
    bins = y[:n].reshape(-1, size)
    return t[:n:size], bins.min(axis=1), bins.max(axis=1)


def time_histories(result, folder, title=""):
    """Histories of a time-domain run (`TimeResult`), one PNG each: ``wheel_rail_force.png`` (kN),
    ``wheelset_acceleration.png`` and ``rail_acceleration.png`` (m/s^2, the wheels and the rail under
    them); one panel per wheelset (right and left wheel), a long record as its min-max envelope per bin
    (`envelope`). Returns the paths."""
    from pathlib import Path

    plt = pyplot()
    t_ms = np.asarray(result.time_s) * 1e3
    force_png, wheelset_png, rail_png = TIME_HISTORY_FILES
    panels = [(force_png, result.force["wheel_rail"] * 1e-3, "wheel-rail force (kN)"),
              (wheelset_png, result.acceleration["wheelset"], "wheel acceleration (m/s$^2$)"),
              (rail_png, result.acceleration["rail_contact"], "rail acceleration under the wheel (m/s$^2$)")]
    paths = []
    for name, values, label in panels:
        fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True, sharey=True)
        for j, ax in enumerate(axes):
            for side, (wheel, colour) in enumerate((("right", "C0"), ("left", "C1"))):
                t, low, high = envelope(t_ms, values[:, 2 * j + side])
                if low is high:
                    ax.plot(t, low, lw=0.7, color=colour, label=wheel)
                else:
                    ax.fill_between(t, low, high, lw=0, color=colour, alpha=0.6, label=f"{wheel} (min-max envelope)")
            ax.set_ylabel(f"wheelset {j + 1}", fontsize=8)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7, ncol=2, loc="upper right")
        axes[-1].set_xlabel("time (ms)")
        fig.supylabel(label, fontsize=9)
        fig.suptitle(f"{title}  [{result.status}]" if result.status != "completed" else title, fontsize=9)
        fig.tight_layout()
        path = Path(folder) / name
        save_figure(fig, path)
        paths.append(path)
    return paths
