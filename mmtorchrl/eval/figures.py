"""Paper-style figures of the evaluation protocols (matplotlib, Agg), also sent to TensorBoard.

Conventions: lengths in a, times in tau, speeds in v_max, on every axis. Several controllers in one
panel: one colour per motor type (`MOTOR_COLOURS`), learned controllers solid, classical ones
dashed, the optimal (DP) controller dotted (`line_style`). Channels are drawn with y (along the
channel) horizontal.
"""
from __future__ import annotations

import os

import numpy as np

from mmtorchrl.eval.render import draw_world

DPI = 100


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 9, "axes.spines.top": False, "axes.spines.right": False,
                         "legend.frameon": False})
    return plt


def colors(k: int):
    plt = _plt()
    return [plt.cm.tab10(i % 10) for i in range(max(k, 1))]


# one colour per motor type (the label's part before " ("; eval.protocols.motor_label)
MOTOR_COLOURS = {"full-control": "tab:blue", "rotor R=1": "tab:orange", "rotor R=3": "tab:green",
                 "rotor R=5": "tab:red", "translator": "tab:purple"}
OTHER_COLOUR = "tab:brown"  # a rotor of another turning radius


def line_style(label: str) -> dict:
    """color and linestyle of a controller's curve from its label "<motor> (<name>)": the motor's
    colour; "(baseline)", "(planner)" and "(explorer)" (classical) dashed, "(DP)" (optimal) dotted, anything else
    (learned) solid."""
    motor, _, rest = str(label).partition(" (")
    kind = rest.rstrip(")")
    ls = "--" if kind in ("baseline", "planner", "explorer") else ":" if kind == "DP" else "-"
    return {"color": MOTOR_COLOURS.get(motor, OTHER_COLOUR), "linestyle": ls}


SPARE_COLOURS = ("tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray", "black", "gold", "navy", "teal",
                 "maroon", "lime", "indigo", "salmon", "darkkhaki", "slateblue")


def line_styles(labels) -> list[dict]:
    """`line_style` of each label; a second controller of the same motor and kind (two learned
    full-control policies, say) takes a spare colour, so that no two curves look alike (once the
    spares run out, curves share a look)."""
    out, seen = [], set()
    for label in labels:
        st = line_style(label)
        if (st["color"], st["linestyle"]) in seen:
            free = [c for c in SPARE_COLOURS if (c, st["linestyle"]) not in seen]
            st = {**st, "color": free[0]} if free else st
        seen.add((st["color"], st["linestyle"]))
        out.append(st)
    return out


def save(fig, path: str, writer=None, tag: str | None = None):
    """PNG at `path` and, with a SummaryWriter, the same figure as an image under `tag`."""
    plt = _plt()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    if writer is not None:
        writer.add_figure(f"evaluate/{tag or os.path.splitext(os.path.basename(path))[0]}", fig, close=False)
    plt.close(fig)
    return path


def _np(x):
    return x.detach().cpu().numpy() if hasattr(x, "detach") else np.asarray(x)


def policy_maps(maps, xs, path, writer=None):
    """Fig. 2: one row per policy, one panel per action (w' red/blue in [-1, 1], v' in [0, 1])."""
    plt = _plt()
    ncol = max(len(names) for _, names, _ in maps)
    fig, axes = plt.subplots(len(maps), ncol, figsize=(3.4 * ncol, 2.9 * len(maps)), squeeze=False)
    x = _np(xs)
    ext = [x[0], x[-1], x[0], x[-1]]
    for r, (label, names, act) in enumerate(maps):
        for c in range(ncol):
            ax = axes[r, c]
            if c >= len(names):
                ax.axis("off")
                continue
            name = names[c]
            im = ax.imshow(_np(act[..., c]).T, origin="lower", extent=ext,
                           cmap="coolwarm" if name == "w'" else "viridis",
                           vmin=-1 if name == "w'" else 0, vmax=1)
            ax.plot([0], [0], "k>", ms=7)
            ax.set_title(f"{label}: {name}", fontsize=8)
            ax.set_xlabel("target x / a")
            ax.set_ylabel("target y / a")
            fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    return save(fig, path, writer, "fig2_policy_maps")


def steering_laws(laws, phis, distance, path, writer=None):
    """Steering law: each action against the heading error of a target `distance` away, one line per policy."""
    plt = _plt()
    names = [n for n in ("w'", "v'") if any(n in ns for _, ns, _ in laws)]
    fig, axes = plt.subplots(1, len(names), figsize=(4.6 * len(names), 3.4), squeeze=False)
    x = _np(phis)
    for c, name in enumerate(names):
        ax = axes[0, c]
        for (label, ns, act), st in zip(laws, line_styles(lb for lb, _, _ in laws)):
            if name in ns:
                ax.plot(x, _np(act[:, ns.index(name)]), lw=1.3, label=label, **st)
        ax.legend(fontsize=6)
        ax.axhline(0, color="0.7", lw=0.6)
        ax.set_xlabel(f"heading error φ of a target {distance:g}a away / rad")
        ax.set_ylabel(name)
        ax.set_xlim(x[0], x[-1])
    fig.tight_layout()
    return save(fig, path, writer, "steering_law")


def local_trajectories(panels, path, writer=None):
    """Fig. 3a-e: per policy, noise-free trajectories (top) and with Brownian motion (bottom)."""
    plt = _plt()
    fig, axes = plt.subplots(2, len(panels), figsize=(3.0 * len(panels), 6.0), squeeze=False)
    for c, (label, targets, row) in enumerate(panels):
        tg = _np(targets)
        cols = colors(len(tg))
        for r, noise in enumerate((False, True)):
            ax = axes[r, c]
            poses = _np(row[noise])
            for k in range(poses.shape[1]):
                ax.plot(poses[:, k, 0], poses[:, k, 1], lw=0.9, color=cols[k])
                ax.plot(tg[k, 0], tg[k, 1], "*", ms=9, color=cols[k])
            ax.plot([0], [0], "ko", ms=3)
            lim = np.abs(tg).max() * 1.6
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_aspect("equal")
            ax.set_title(f"{label}\n{'with' if noise else 'without'} Brownian motion", fontsize=8)
            ax.set_xlabel("x / a")
            ax.set_ylabel("y / a")
    fig.tight_layout()
    return save(fig, path, writer, "fig3ae_local_trajectories")


def animate_trajectories(panels, path, frames: int = 50, fps: int = 10):
    """GIF of the noisy local trajectories, every policy in its own panel (PillowWriter)."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, axes = plt.subplots(1, len(panels), figsize=(2.6 * len(panels), 2.8), squeeze=False)
    lines, dots, data = [], [], []
    for c, (label, targets, row) in enumerate(panels):
        ax = axes[0, c]
        tg = _np(targets)
        poses = _np(row[True])
        cols = colors(len(tg))
        lim = np.abs(tg).max() * 1.6
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=8)
        for k in range(poses.shape[1]):
            ax.plot(tg[k, 0], tg[k, 1], "*", ms=8, color=cols[k])
            (ln,) = ax.plot([], [], lw=0.8, color=cols[k])
            (dt,) = ax.plot([], [], "o", ms=3, color=cols[k])
            lines.append(ln)
            dots.append(dt)
            data.append(poses[:, k])
    T = max(len(d) for d in data)
    idx = np.unique(np.linspace(1, T, min(frames, T)).astype(int))

    def update(i):
        for ln, dt, d in zip(lines, dots, data):
            ln.set_data(d[:i, 0], d[:i, 1])
            dt.set_data(d[i - 1:i, 0], d[i - 1:i, 1])
        return lines + dots

    anim = FuncAnimation(fig, update, frames=idx, blit=True)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=60)
    plt.close(fig)
    return path


def distance_vs_time(curves, path, writer=None):
    """Fig. 3f (no noise) and g (noise): motor-target distance vs time, mean and one run."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), squeeze=False)
    styles = dict(zip(dict.fromkeys(c[0] for c in curves), line_styles(dict.fromkeys(c[0] for c in curves))))
    for label, noise, times, dist in curves:
        ax = axes[0, int(noise)]
        t, d = _np(times), _np(dist)
        st = styles[label]
        ax.plot(t, d.mean(1), lw=1.4, label=label, **st)
        ax.plot(t, d[:, 0], lw=0.6, alpha=0.5, color=st["color"])
    for k, ax in enumerate(axes[0]):
        ax.axhline(1.0, color="grey", ls=":", lw=0.8)
        ax.set_xlabel("t / τ")
        ax.set_ylabel("|r - r_T| / a")
        ax.set_title("target 10a ahead, " + ("with" if k else "without") + " Brownian motion (mean; thin: one run)",
                     fontsize=8)
    axes[0, 1].legend(fontsize=7)
    fig.tight_layout()
    return save(fig, path, writer, "fig3fg_distance_vs_time")


def transport(curves, path, writer=None, v_max: float = 20.0, title: str = "", tag: str = "transport", ax=None):
    """Mean travelled distance along the target direction vs time, +- std, dashed: v_max t."""
    plt = _plt()
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(4.8, 3.4))
    tmax = 0.0
    for (label, times, along), st in zip(curves, line_styles(c[0] for c in curves)):
        t, a = _np(times), _np(along)
        m, s = a.mean(1), a.std(1)
        ax.plot(t, m, lw=1.3, label=label, **st)
        ax.fill_between(t, m - s, m + s, color=st["color"], alpha=0.12, lw=0)
        tmax = max(tmax, float(t[-1]))
    ax.plot([0, tmax], [0, v_max * tmax], color="0.4", ls="-.", lw=0.8, label="v_max t")
    ax.set_xlabel("t / τ")
    ax.set_ylabel("travelled distance / a")
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=7)
    if own:
        fig.tight_layout()
        return save(fig, path, writer, tag)


def trajectory_panels(trajs, obstacle_map, path, writer=None, tag="trajectories", targets=None,
                      single=False):
    """A few trajectories per policy ((T, k, 3) array or list of (T_i, 3)): one panel per policy,
    or with `single` all policies in one panel, one colour each (Fig. 4a)."""
    plt = _plt()
    n = 1 if single else max(1, len(trajs))
    fig, axes = plt.subplots(1, n, figsize=(7.0, 3.4) if single else (3.2 * n, 3.2), squeeze=False)
    styles = line_styles(lb for lb, _ in trajs)
    for k_pol, (label, tr) in enumerate(trajs):
        ax = axes[0, 0 if single else k_pol]
        items = [tr[:, k] for k in range(tr.shape[1])] if hasattr(tr, "shape") else list(tr)
        for k, p in enumerate(items):
            p = _np(p)
            st = styles[k_pol] if single else {"color": colors(len(items))[k], "linestyle": "-"}
            ax.plot(p[:, 0], p[:, 1], lw=0.8, label=label if single and k == 0 else None, **st)
            ax.plot(p[0, 0], p[0, 1], "ko", ms=3)
        if targets is not None:
            tg = _np(targets).reshape(-1, 2)
            ax.plot(tg[:, 0], tg[:, 1], "*", color="crimson", ms=10)
        if not single:
            ax.set_title(label, fontsize=8)
            ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x / a")
        ax.set_ylabel("y / a")
    if single:
        axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return save(fig, path, writer, tag)


def sigma_vs_lambda(curves, path, writer=None):
    """Fig. 4c: steady-state localization error vs disturbance lambda, 95% CI error bars."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.8, 3.4))
    for (label, lams, means, cis), st in zip(curves, line_styles(c[0] for c in curves)):
        m = np.array([np.nan if v is None else v for v in means], dtype=float)
        lo = np.array([np.nan if c[0] is None else c[0] for c in cis], dtype=float)
        hi = np.array([np.nan if c[1] is None else c[1] for c in cis], dtype=float)
        yerr = np.nan_to_num(np.stack([m - lo, hi - m]), nan=0.0)
        ax.errorbar(lams, m, yerr=yerr, marker="o", ms=3, lw=1.1, capsize=2, label=label, **st)
    ax.set_yscale("log")  # sigma spans decades from the full-control motor to a wide-circling rotor
    ax.set_xlabel("λ = sqrt(D_t t_c) / (v_max t_c)  (noise level, dimensionless)")
    ax.set_ylabel("σ = <|r - r_T|> / a")
    ax.set_title("localization error (steady state, 95% CI)", fontsize=8)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save(fig, path, writer, "fig4c_sigma_vs_lambda")


def map_trajectories(panels, names, path, writer=None, tag="map_trajectories", columns: int = 5):
    """A block of rows per policy, a cell per map (at most `columns` maps a row), a few trajectories
    each on the map's obstacles. panels: [(label, {name: (obstacle grid (H, W), [(T_i, >=2) x, y],
    goal (2,))})]; a policy without a name leaves its cell empty. Cells keep the maps' aspect (y along
    the map drawn horizontally)."""
    plt = _plt()
    aspect = max(_np(per[n][0]).shape[0] / _np(per[n][0]).shape[1] for _, per in panels for n in names if n in per)
    cols = min(len(names), columns)
    per_policy = -(-len(names) // cols)  # rows of cells per policy
    cell = min(5.2, 13.0 / cols)
    fig, axes = plt.subplots(len(panels) * per_policy, cols, squeeze=False,
                             figsize=(cell * cols, (0.35 + cell * aspect) * len(panels) * per_policy))
    for ax in axes.flat:
        ax.axis("off")
    for r, (label, per_map) in enumerate(panels):
        for c, name in enumerate(names):
            if name not in per_map:
                continue
            ax = axes[r * per_policy + c // cols, c % cols]
            ax.axis("on")
            ax.set_xticks([])
            ax.set_yticks([])
            omap, trajs, goal = per_map[name]
            draw_world(ax, omap)
            for k, p in enumerate(trajs):
                p = _np(p)
                ax.plot(p[:, 1], p[:, 0], lw=0.8, color=colors(len(trajs))[k])
            g = _np(goal).reshape(-1)
            ax.plot(g[1], g[0], "*", color="crimson", ms=9)
            ax.set_aspect("equal")
            ax.set_title(f"{label}, {str(name).replace('_', ' ')}", fontsize=7)
    fig.tight_layout()
    return save(fig, path, writer, tag)


def channel_trajectories(panels, worlds, path, writer=None):
    """Fig. 5a-d: one row per policy, one column per channel, a few trajectories each."""
    return map_trajectories(panels, worlds, path, writer, "fig5ad_channel_trajectories")


def channel_transport(curves_by_world, path, writer=None):
    """Fig. 5e: transport in the unbounded square and cross channels."""
    plt = _plt()
    worlds = list(curves_by_world)
    fig, axes = plt.subplots(1, len(worlds), figsize=(4.8 * len(worlds), 3.4), squeeze=False)
    for ax, w in zip(axes[0], worlds):
        transport(curves_by_world[w], None, ax=ax, title=f"unbounded {w.replace('_', ' ')}")
    fig.tight_layout()
    return save(fig, path, writer, "fig5e_channel_transport")


def channel_period(periods_by_world, maps, path, writer=None):
    """(Not a paper figure) where the time goes in one period of each unbounded channel, from the
    transport runs: left, tau spent per column (y mod period) per period travelled (log scale), one
    line per policy (the legend gives its sum, the time per period), over the fraction of the column
    that is obstacle (grey); right, one occupancy image per policy (log of the control steps spent
    per pixel) over the period's obstacles. periods_by_world: {world: [(label, per_col, counts)]};
    maps: {world: the obstacle map of one period}."""
    plt = _plt()
    worlds = [w for w, v in periods_by_world.items() if v]
    k = max(len(periods_by_world[w]) for w in worlds)
    fig, axes = plt.subplots(len(worlds), 1 + k, figsize=(2.0 * (2 + k), 2.4 * len(worlds)), squeeze=False,
                             gridspec_kw={"width_ratios": [2.0] + [1.0] * k})
    for r, w in enumerate(worlds):
        ax = axes[r, 0]
        entries = periods_by_world[w]
        omap = _np(maps[w])
        cols = np.arange(omap.shape[1])
        blocked = omap.mean(0)
        ax2 = ax.twinx()
        ax2.bar(cols, blocked, width=1.0, color="0.88", zorder=0)
        ax2.set_ylim(0, 1)
        ax2.set_yticks([])
        ax.set_zorder(ax2.get_zorder() + 1)
        ax.patch.set_visible(False)
        for (label, per_col, _), st in zip(entries, line_styles(e[0] for e in entries)):
            t = _np(per_col)
            ax.plot(cols, t, lw=1.2, label=f"{label}: {t.sum():.2f} τ", **st)
        ax.set_xlabel("column y mod period / a")
        ax.set_ylabel("τ per period travelled")
        ax.set_yscale("log")  # a slow motor (the translator) would flatten the others on a linear scale
        ax.set_title(f"unbounded {w.replace('_', ' ')}", fontsize=8)
        ax.legend(fontsize=6)
        for c, (label, _, counts) in enumerate(entries):
            a = axes[r, 1 + c]
            m = _np(counts)
            img = np.ma.masked_where(m <= 0, np.log10(np.maximum(m, 1e-9)))
            draw_world(a, maps[w])
            a.imshow(img, cmap="viridis", origin="lower", interpolation="nearest",
                     extent=[-0.5, m.shape[1] - 0.5, -0.5, m.shape[0] - 0.5])
            a.set_title(label, fontsize=6)
            a.set_xticks([])
            a.set_yticks([])
        for a in axes[r, 1 + len(entries):]:
            a.set_visible(False)
    fig.tight_layout()
    return save(fig, path, writer, "fig5g_channel_period")


def _hist(ax, x, bins, lo, hi, color, label):
    x = _np(x)
    x = x[np.isfinite(x)]
    if x.size:
        ax.hist(x, bins=bins, range=(lo, hi), density=True, histtype="step", lw=1.3, color=color, label=label)


def _histogram_panels(hists, colours, path, writer, tag, xlabel, bins, vline=None, log=False):
    """One panel per policy (hists: (policy, variant, times)), one step histogram per variant."""
    plt = _plt()
    labels = list(dict.fromkeys(h[0] for h in hists))
    ncol = min(len(labels), 4)  # rows of at most 4 panels
    nrow = -(-len(labels) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.4 * ncol, 3.0 * nrow), squeeze=False)
    for ax in axes.reshape(-1)[len(labels):]:
        ax.set_visible(False)
    for ax, label in zip(axes.reshape(-1), labels):
        mine = [h for h in hists if h[0] == label]
        vals = np.concatenate([_np(h[2]) for h in mine])
        vals = vals[np.isfinite(vals)]
        hi = max(float(vals.max()) if vals.size else 1.0, vline or 0.0) * 1.05
        for _, variant, times in mine:
            _hist(ax, times, bins, 0.0, hi, colours.get(variant, "k"), variant.replace("_", " "))
        if vline is not None:
            ax.axvline(vline, color="grey", ls="--", lw=0.8)
        if log:
            ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("probability density")
        ax.set_title(label, fontsize=8)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    return save(fig, path, writer, tag)


def first_passage(hists, worlds, path, writer=None, bins: int = 40):
    """Fig. 5f: first-passage time distributions, square vs cross, one panel per policy (log y)."""
    return _histogram_panels(hists, dict(zip(worlds, colors(len(worlds)))), path, writer, "fig5f_first_passage",
                             "first passage time / τ", bins, log=True)


def arrival_histograms(hists, T_c, path, writer=None, bins: int = 40):
    """Fig. 6d: arrival-time histograms with and without the arrival-time constraint."""
    return _histogram_panels(hists, {"unconstrained": "tab:blue", "constrained": "tab:red"}, path, writer,
                             "fig6d_arrival_histograms", "arrival time / τ", bins, vline=T_c)


def arrival_by_family(bars, path, writer=None, time_limit: float | None = None):
    """Generalisation: the fraction of runs arriving within the time limit, per map family (groups)
    and controller (bars in its `line_styles` colour, hatched for a classical one), with the Wilson
    95% interval. bars: (family, label, proportion dict)."""
    plt = _plt()
    families = list(dict.fromkeys(b[0] for b in bars))
    labels = list(dict.fromkeys(b[1] for b in bars))
    styles = dict(zip(labels, line_styles(labels)))
    got = {(f, lb): p for f, lb, p in bars}
    width = 0.8 / max(1, len(labels))
    fig, ax = plt.subplots(figsize=(min(12.0, 3.0 + 0.25 * len(families) * len(labels)), 3.4))
    for k, label in enumerate(labels):
        xs = [i + (k - (len(labels) - 1) / 2) * width for i, f in enumerate(families) if (f, label) in got]
        ps = [got[(f, label)] for f in families if (f, label) in got]
        mean = np.array([p["mean"] or 0.0 for p in ps])
        lo = np.array([p["ci95"][0] if p["ci95"][0] is not None else m for p, m in zip(ps, mean)])
        hi = np.array([p["ci95"][1] if p["ci95"][1] is not None else m for p, m in zip(ps, mean)])
        st = styles[label]
        ax.bar(xs, mean, width, color=st["color"], hatch="//" if st["linestyle"] != "-" else None,
               edgecolor="white", label=label)
        ax.errorbar(xs, mean, yerr=[mean - lo, hi - mean], fmt="none", ecolor="k", lw=0.8, capsize=2)
    ax.set_xticks(range(len(families)), families, rotation=30, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("arrived" + (f" within {time_limit:g} τ" if time_limit else ""))
    ax.legend(fontsize=7, bbox_to_anchor=(1.02, 1), loc="upper left")
    fig.tight_layout()
    return save(fig, path, writer, "generalisation_arrival")
