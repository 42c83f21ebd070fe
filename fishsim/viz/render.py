"""Drawing a recording with matplotlib, from what the ``.rrd`` holds (:func:`render_replay_png`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fishsim.atomic import atomic_path
from fishsim.viz.readback import read_recording

__all__ = ["render_replay_png"]


def render_replay_png(path: str | Path, png: str | Path, *, n_frames: int = 3, start: float = 0.0,
                      series: str = "/series/joint_angle") -> Path:
    """Draw a recording's fish view at ``n_frames`` evenly spaced samples with matplotlib.

    Everything drawn is read back from the ``.rrd`` (not from the trajectory): top panel the
    fish outlines, force-coloured legs, fin, fluid arrows and head / tail paths (later frames
    darker) from simulation time ``start`` (s) to the end; bottom panel the ``series`` entity
    over time with the frame times marked.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    data = read_recording(path)
    times = data["/fish/body"]["sim_time"]
    if len(times) == 0:
        raise ValueError(f"{str(path)!r} has no fish geometry to draw")
    first = int(np.searchsorted(times, start))
    rows = np.unique(np.linspace(min(first, len(times) - 1), len(times) - 1, max(1, n_frames)).round().astype(int))

    def unpack(packed):
        packed = np.asarray(packed, dtype=np.uint32)
        return np.stack([(packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255], -1) / 255.0

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 7.5), gridspec_kw={"height_ratios": [3, 1.3]})
    for name, colour in (("head", "0.5"), ("tail", "tab:orange")):
        xy = np.asarray(data[f"/fish/path/{name}"]["static"]["LineStrips2D:strips"][0][0])
        top.plot(xy[:, 0], xy[:, 1], color=colour, lw=1, label=f"{name} path")
    for n_drawn, r in enumerate(rows):
        alpha = 0.35 + 0.65 * n_drawn / max(1, len(rows) - 1)
        body = np.asarray(data["/fish/body"]["LineStrips2D:strips"][r])
        top.add_collection(LineCollection(body, colors="steelblue", lw=1.2, alpha=alpha))
        fin = np.asarray(data["/fish/fin"]["LineStrips2D:strips"][r])
        top.add_collection(LineCollection(fin, colors="navy", lw=3, alpha=alpha))
        legs = np.asarray(data["/fish/legs"]["LineStrips2D:strips"][r])
        top.add_collection(LineCollection(legs, colors=unpack(data["/fish/legs"]["LineStrips2D:colors"][r]), lw=2.5))
        if "/fish/fluid_force" in data:
            origin = np.asarray(data["/fish/fluid_force"]["Arrows2D:origins"][r])
            vector = np.asarray(data["/fish/fluid_force"]["Arrows2D:vectors"][r])
            top.quiver(origin[:, 0], origin[:, 1], vector[:, 0], vector[:, 1], angles="xy", scale_units="xy",
                       scale=1, color="c", width=0.002, alpha=alpha)
        top.annotate(f"{times[r]:.2f} s", body[0][0], fontsize=7, color="0.3")
    top.set_aspect("equal")
    top.autoscale_view()
    (x0, x1), (y0, y1) = top.get_xlim(), top.get_ylim()
    if y1 - y0 < 0.25 * (x1 - x0):  # a fish swimming straight: keep the panel readable
        mid, half = 0.5 * (y0 + y1), 0.125 * (x1 - x0)
        top.set_ylim(mid - half, mid + half)
    top.set_xlabel("world x (m)")
    top.set_ylabel("world y (m)")
    top.set_title("fishsim replay drawn from the .rrd: legs coloured by spring force (viridis, 0 to f_max; "
                  "magenta: preload lost), fluid forces cyan", fontsize=9)
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)  # outside: off the fish
    values = np.asarray(data[series]["Scalars:scalars"])
    names = data[series]["static"].get("SeriesLines:names", [[]])[0]
    for c in range(values.shape[1]):
        bottom.plot(data[series]["sim_time"], values[:, c], lw=1, label=names[c] if c < len(names) else None)
    for r in rows:
        bottom.axvline(times[r], color="0.8", lw=0.8)
    bottom.set_xlabel("sim_time (s)")
    bottom.set_ylabel(series.rsplit("/", 1)[-1])
    bottom.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    out = Path(png)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return out
