"""What a finished sweep shows: a short text summary and a few figures of the tracking error.

The metric is the second-half position RMS (``position_error_rms_second_half_m``). An axis is
*discrete* when it was not drawn at random and has at most :data:`MAX_CATEGORIES`
distinct values (rates, gains, a few seeds): the figures then show the spread over the
other axes per value, and the first two discrete axes a grid. Other axes (random
samples, long ranges) get a scatter plot, except seed axes, whose values mean nothing.
"""

import math
from pathlib import Path

import numpy as np

from ..outputs import safe_name, save_figure
from ..text import number

METRIC, METRIC_TEXT = "position_error_rms_second_half_m", "position RMS, 2nd half [m]"
MAX_CATEGORIES = 12


def _discrete(spec, rows):
    out = []
    for a in spec.axes:
        if not a.random and len(set(a.values)) <= MAX_CATEGORIES and len(set(a.values)) > 1:
            out.append(a.name)
    return out


def _continuous(spec):
    return [a.name for a in spec.axes if (a.random or len(set(a.values)) > MAX_CATEGORIES)
            and not a.name.endswith(".seed") and isinstance(a.values[0], (int, float))
            and not isinstance(a.values[0], bool)]


def _ok(row):
    return row["status"] == "ok" and isinstance(row.get(METRIC), (int, float))


def _stats(values):
    a = np.asarray(values, float)
    return {"n": len(a), "median": float(np.median(a)), "mean": float(a.mean()),
            "p95": float(np.percentile(a, 95)), "max": float(a.max()), "min": float(a.min())}


def _levels(rows, axis):
    return sorted({r[axis] for r in rows}, key=lambda v: (isinstance(v, str), v))


def _cell(rows):
    ok = [r[METRIC] for r in rows if _ok(r)]
    failed = len(rows) - len(ok)
    if not ok:
        return f"failed {failed}/{len(rows)}" if rows else "-"
    text = f"{np.median(ok):.4f}"
    return text + (f" ({failed} failed)" if failed else "")


def summary_text(rows, spec, result) -> str:
    """The lines ``triwheel sweep`` prints at the end (and writes to summary.txt)."""
    ok = [r for r in rows if _ok(r)]
    failed = [r for r in rows if r["status"] != "ok"]
    lines = [f"sweep {spec.name}: {len(rows)} of {len(spec.points)} runs, {len(rows) - len(failed)} ok, "
             f"{len(failed)} failed; {result.get('workers', 0)} workers, {result.get('wall_time_s', 0):.1f} s wall"]
    lines += [f"table: {', '.join(str(p) for p in result.get('table', []))}"]
    if ok:
        s = _stats([r[METRIC] for r in ok])
        worst = max(ok, key=lambda r: r[METRIC])
        lines.append(f"{METRIC_TEXT} over {s['n']} ok runs: median {s['median']:.4f}, mean {s['mean']:.4f}, "
                     f"p95 {s['p95']:.4f}, max {s['max']:.4f} (run {worst['run']}), min {s['min']:.4f}")
        finals = [r["position_error_final_m"] for r in ok if isinstance(r.get("position_error_final_m"), float)]
        if finals:
            f = _stats(finals)
            lines.append(f"final position error [m]: median {f['median']:.4f}, max {f['max']:.4f}")
    for axis in _continuous(spec):
        pairs = [(r[axis], r[METRIC]) for r in ok if isinstance(r.get(axis), (int, float))]
        if len(pairs) >= 5 and len({x for x, _ in pairs}) > 1:
            x, y = np.array(pairs, float).T
            lines.append(f"{METRIC_TEXT} against {axis} (range {x.min():.4g} to {x.max():.4g}): "
                         f"correlation {np.corrcoef(x, y)[0, 1]:+.2f}")
    discrete = _discrete(spec, rows)
    if len(discrete) >= 2:
        a, b = discrete[:2]
        lines.append(f"median {METRIC_TEXT} by {a} (rows) x {b} (columns), over the other axes:")
        cols = _levels(rows, b)
        table = [[""] + [number(c) for c in cols]]
        for va in _levels(rows, a):
            table.append([number(va)] + [_cell([r for r in rows if r[a] == va and r[b] == vb]) for vb in cols])
        widths = [max(len(t[i]) for t in table) for i in range(len(cols) + 1)]
        lines += ["  " + "  ".join(t[i].rjust(widths[i]) for i in range(len(t))) for t in table]
    for axis in discrete:
        lines.append(f"by {axis}: " + "; ".join(f"{number(v)}: {_cell([r for r in rows if r[axis] == v])}"
                                                for v in _levels(rows, axis)))
    if failed:
        lines.append(f"failed runs ({len(failed)}):")
        for r in failed[:5]:
            values = ", ".join(f"{k}={number(r[k])}" for k in spec.axis_names)
            lines.append(f"  run {r['run']} ({values}): {r['error']}")
        if len(failed) > 5:
            lines.append(f"  ... and {len(failed) - 5} more (see the table)")
    if result.get("plots"):
        lines.append(f"plots: {', '.join(str(p) for p in result['plots'])}")
    return "\n".join(lines) + "\n"


def make_plots(rows, spec, out_dir) -> list:
    """The sweep's figures in ``out_dir``; the paths written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..log_ticks import readable_log_axis
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    discrete = _discrete(spec, rows)
    ok = [r for r in rows if _ok(r)]
    for axis in discrete[:3]:
        levels = _levels(rows, axis)
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        data = [[r[METRIC] for r in ok if r[axis] == v] for v in levels]
        pos = np.arange(len(levels))
        filled = [i for i, d in enumerate(data) if d]
        if filled:
            ax.boxplot([data[i] for i in filled], positions=pos[filled], widths=0.5, showfliers=False)
        rng = np.random.default_rng(0)
        for i, d in enumerate(data):
            ax.plot(pos[i] + rng.uniform(-0.12, 0.12, len(d)), d, "o", ms=3.5, alpha=0.6, color="tab:blue")
        labels = []
        for v in levels:
            n_fail = sum(1 for r in rows if r[axis] == v and not _ok(r))
            labels.append(number(v) + (f"\n{n_fail} failed" if n_fail else ""))
        ax.set_xticks(pos, labels)
        for label in ax.get_xticklabels():
            if "failed" in label.get_text():
                label.set_color("tab:red")
        ax.set_xlabel(axis)
        ax.set_ylabel(METRIC_TEXT)
        if ok and min(r[METRIC] for r in ok) > 0:
            ax.set_yscale("log")
            readable_log_axis(ax)
        others = [a for a in spec.axis_names if a != axis]
        ax.set_title(f"{spec.name}: spread over {', '.join(others) or 'nothing'}", fontsize=9)
        ax.grid(True, alpha=0.3)
        paths.append(_save(fig, out_dir / f"rms_by_{safe_name(axis)}.png"))
    if len(discrete) >= 2:
        a, b = discrete[:2]
        la, lb = _levels(rows, a), _levels(rows, b)
        grid = np.full((len(la), len(lb)), np.nan)
        for i, va in enumerate(la):
            for j, vb in enumerate(lb):
                vals = [r[METRIC] for r in ok if r[a] == va and r[b] == vb]
                if vals:
                    grid[i, j] = np.median(vals)
        fig, ax = plt.subplots(figsize=(1.4 * len(lb) + 2.5, 0.8 * len(la) + 2.0))
        finite = grid[np.isfinite(grid)]
        if finite.size:
            from matplotlib.colors import LogNorm
            norm = LogNorm(finite.min(), max(finite.max(), finite.min() * 1.01)) if finite.min() > 0 else None
            im = ax.imshow(np.ma.masked_invalid(grid), cmap="viridis", norm=norm, aspect="auto")
            fig.colorbar(im, ax=ax, label=f"median {METRIC_TEXT}")
        for i, va in enumerate(la):
            for j, vb in enumerate(lb):
                cell = [r for r in rows if r[a] == va and r[b] == vb]
                n_fail = sum(1 for r in cell if not _ok(r))
                text = "" if math.isnan(grid[i, j]) else f"{grid[i, j]:.3f}"
                if n_fail:
                    text += ("\n" if text else "") + f"failed {n_fail}/{len(cell)}"
                ax.text(j, i, text, ha="center", va="center", fontsize=8,
                        color="tab:red" if math.isnan(grid[i, j]) else "white")
        ax.set_xticks(range(len(lb)), [number(v) for v in lb])
        ax.set_yticks(range(len(la)), [number(v) for v in la])
        ax.set_xlim(-0.5, len(lb) - 0.5)
        ax.set_ylim(len(la) - 0.5, -0.5)
        ax.set_xlabel(b)
        ax.set_ylabel(a)
        ax.set_title(f"{spec.name}: median {METRIC_TEXT}", fontsize=9)
        paths.append(_save(fig, out_dir / "rms_grid.png"))
    for axis in _continuous(spec)[:4]:
        fig, ax = plt.subplots(figsize=(6.0, 4.0))
        ax.plot([r[axis] for r in ok], [r[METRIC] for r in ok], "o", ms=4, alpha=0.7, label="ok")
        bad = [r for r in rows if not _ok(r)]
        if bad:
            top = max((r[METRIC] for r in ok), default=1.0)
            ax.plot([r[axis] for r in bad], [top] * len(bad), "x", color="tab:red", label="failed")
            ax.legend(fontsize=8)
        ax.set_xlabel(axis)
        ax.set_ylabel(METRIC_TEXT)
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{spec.name}", fontsize=9)
        paths.append(_save(fig, out_dir / f"rms_vs_{safe_name(axis)}.png"))
    if len(ok) >= 10:
        fig, ax = plt.subplots(figsize=(6.0, 4.0))
        values = [r[METRIC] for r in ok]
        ax.hist(values, bins=min(30, max(5, len(values) // 3)), color="tab:blue", alpha=0.8)
        ax.axvline(np.median(values), color="k", ls="--", label=f"median {np.median(values):.3f} m")
        ax.axvline(np.percentile(values, 95), color="tab:red", ls=":",
                   label=f"95 % {np.percentile(values, 95):.3f} m")
        ax.set_xlabel(METRIC_TEXT)
        ax.set_ylabel("runs")
        ax.legend(fontsize=8)
        ax.set_title(f"{spec.name}: {len(ok)} ok runs of {len(rows)}", fontsize=9)
        paths.append(_save(fig, out_dir / "rms_histogram.png"))
    return paths


def _save(fig, path):
    import matplotlib.pyplot as plt
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
