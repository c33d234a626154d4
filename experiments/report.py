"""The report of a run, rebuilt from its results.parquet alone (`occbench report RUN_DIR`).

Writes into the run folder: report.md; table2.csv (Pred->GT / GT->Pred per vehicle and
density, each sampler, and the mean), table3.csv (t1, t2, t3 per vehicle and density),
speedups.csv (Fig. 9), clearance.csv (footprint, clearance and false-safe figures per method
and density) and clearance_by_occlusion.csv; fig6_errors.png, fig7_times.png,
fig8_generation.png, fig9_speedups.png. The paper's figures (experiments.paper_figures)
stand beside ours. Errors are in normalised units x 1000.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.method_colours import method_colour
from experiments.paper_figures import TABLE2, TABLE3, paper_speedup

ORIGINAL, IMPROVED = "pfnet/ifps_reference", "pfnet/cell_ifps"
OCCLUSION_BINS = (0.0, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


def _load(run: Path):
    import pandas as pd

    path = run / "results.parquet"
    if not path.is_file():
        raise ValueError(f"{run}: no results.parquet (is it a run folder of occbench run?)")
    try:
        frame = pd.read_parquet(path)
    except Exception as error:  # pyarrow raises several kinds for a broken file
        raise ValueError(f"{path}: unreadable ({type(error).__name__}: {error})") from None
    needed = {"situation", "vehicle", "density", "method", "pred_gt", "gt_pred", "t1_ms", "t2_ms", "t3_ms"}
    if not needed <= set(frame.columns):
        raise ValueError(f"{path}: missing columns {sorted(needed - set(frame.columns))}")
    return with_targets(frame)


def with_targets(frame):
    """The rows with a "target" column, situation/vehicle, the tables' columns."""
    frame["target"] = frame["situation"] + "/" + frame["vehicle"]
    return frame


def errors_by_density(frame):
    """Fig. 6's data: mean Pred->GT and GT->Pred (x1000) over the targets, a row per (method,
    density) of the scored rows."""
    scored = frame[frame["method"] != "ground_truth"]
    return 1e3 * scored.groupby(["method", "density"], sort=True)[["pred_gt", "gt_pred"]].mean()


def markdown_table(table, floatfmt: str = "{:.3f}") -> str:
    header = "| " + " | ".join(str(c) for c in table.columns) + " |"
    lines = [header, "|" + "---|" * len(table.columns)]
    for row in table.itertuples(index=False):
        cells = [floatfmt.format(v) if isinstance(v, float) else str(v) for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table2(frame):
    """Rows (density, method) x columns per target + mean: 'Pred->GT / GT->Pred' x 1000."""
    import pandas as pd

    scored = frame[frame["method"] != "ground_truth"]
    rows = []
    for (density, method), group in scored.groupby(["density", "method"], sort=True):
        row = {"density": int(density), "method": method}
        for target, g in group.groupby("target", sort=True):
            row[target] = f"{1e3 * g['pred_gt'].mean():.3f}/{1e3 * g['gt_pred'].mean():.3f}"
        row["mean"] = f"{1e3 * group['pred_gt'].mean():.3f}/{1e3 * group['gt_pred'].mean():.3f}"
        paper = TABLE2.get(int(density), {}).get({ORIGINAL: "original", IMPROVED: "improved"}.get(method, ""))
        row["paper mean"] = f"{paper[0]:.3f}/{paper[1]:.3f}" if paper else ""
        rows.append(row)
    return pd.DataFrame(rows)


def table3(frame):
    """Rows (density, sampler) with t1, t2, t3 ms per target and their means, paper's beside."""
    import pandas as pd

    rows = []
    timed = frame[frame["method"].str.startswith("pfnet/")]
    for (density, method), group in timed.groupby(["density", "method"], sort=True):
        row = {"density": int(density), "method": method}
        for target, g in group.groupby("target", sort=True):
            row[target] = f"{g['t1_ms'].mean():.2f}/{g['t2_ms'].mean():.2f}/{g['t3_ms'].mean():.2f}"
        row["mean t1/t2/t3"] = (
            f"{group['t1_ms'].mean():.2f}/{group['t2_ms'].mean():.2f}/{group['t3_ms'].mean():.2f}"
        )
        paper = TABLE3.get(int(density), {}).get({ORIGINAL: "original", IMPROVED: "improved"}.get(method, ""))
        row["paper mean"] = "/".join(f"{v:.1f}" for v in paper) if paper else ""
        rows.append(row)
    return pd.DataFrame(rows)


def speedups(frame):
    """Per density: t1 and t3 of the original over Cell-IFPS, ours and the paper's."""
    import pandas as pd

    rows = []
    for density, group in frame.groupby("density", sort=True):
        o, i = group[group["method"] == ORIGINAL], group[group["method"] == IMPROVED]
        if o.empty or i.empty:
            continue
        p1, p3 = paper_speedup(int(density)) if int(density) in TABLE3 else (np.nan, np.nan)
        rows.append(
            {
                "density": str(int(density)),
                "t1 speedup": o["t1_ms"].mean() / i["t1_ms"].mean(),
                "t3 speedup": o["t3_ms"].mean() / i["t3_ms"].mean(),
                "paper t1 speedup": p1,
                "paper t3 speedup": p3,
            }
        )
    return pd.DataFrame(rows)


def clearance_table(frame, by: str = "density"):
    """Per method and density (or occlusion bin): the footprint's mean absolute length and
    width errors and their means signed (the bias: negative when the fitted footprint comes out
    smaller than the car, the direction a planner pays for in paths wrongly called clear), the
    clearance errors (m) and the false-safe rate."""
    import pandas as pd

    data = frame.copy()
    if by == "occlusion":
        data["occlusion bin"] = pd.cut(data["occlusion"], OCCLUSION_BINS, include_lowest=True).astype(str)
        by = "occlusion bin"
    rows = []
    for (key, method), g in data.groupby([by, "method"], sort=True):
        rows.append(
            {
                by: key if by != "density" else int(key),
                "method": method,
                "targets": len(g),
                "length err m": g["length_error"].abs().mean(),
                "width err m": g["width_error"].abs().mean(),
                "length bias m": g["length_error"].mean(),
                "width bias m": g["width_error"].mean(),
                "keep-lane clearance err m": g["keep_lane_error"].abs().mean(),
                "pass clearance err m": g["pass_error"].mean(),
                "false-safe rate": g["false_safe"].mean(),
            }
        )
    return pd.DataFrame(rows)


def _figures(frame, run: Path) -> list[Path]:
    """The paper's Figs. 6-9 as PNG files in run (Fig. 9 only where both PF-Nets ran)."""
    import matplotlib

    matplotlib.use("Agg")
    scored = frame[frame["method"] != "ground_truth"]
    written = [_error_figure(frame, scored, run), *_time_figures(scored, run)]
    table = speedups(frame)
    if not table.empty:
        written.append(_speedup_figure(table, run))
    return written


def _error_figure(frame, scored, run: Path) -> Path:
    """Fig. 6: both errors of every method against density, the paper's lines beside."""
    import matplotlib.pyplot as plt

    means = errors_by_density(frame)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, column, title in ((axes[0], "pred_gt", "(a) Pred->GT"), (axes[1], "gt_pred", "(b) GT->Pred")):
        for method in sorted(scored["method"].unique()):
            line = means.loc[method, column]
            ax.plot(line.index, line.values, marker="o", label=method, color=method_colour(method))
        key = 0 if column == "pred_gt" else 1
        for algo, style in (("original", "k--"), ("improved", "k:")):
            ax.plot(list(TABLE2), [TABLE2[d][algo][key] for d in TABLE2], style, label=f"paper {algo}")
        ax.set(xlabel="points", ylabel="error x 1000 (normalised)", title=title)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    return _save(fig, run / "fig6_errors.png")


def _time_figures(scored, run: Path) -> list[Path]:
    """Figs. 7 and 8: the PF-Nets' times against density, the paper's lines beside."""
    import matplotlib.pyplot as plt

    densities = sorted(scored["density"].unique())
    timed = [m for m in (ORIGINAL, IMPROVED) if m in set(scored["method"])]
    written = []
    for name, columns, title in (
        ("fig7_times.png", ("t3_ms", "t1_ms"), ("(a) total time t3", "(b) sampling time t1")),
        ("fig8_generation.png", ("t2_ms",), ("generation time t2",)),
    ):
        fig, axes = plt.subplots(1, len(columns), figsize=(5.5 * len(columns), 4), squeeze=False)
        for ax, column, panel in zip(axes[0], columns, title, strict=True):
            index = {"t1_ms": 0, "t2_ms": 1, "t3_ms": 2}[column]
            for method in timed:
                ax.plot(
                    densities,
                    [
                        scored[(scored.method == method) & (scored.density == d)][column].mean()
                        for d in densities
                    ],
                    marker="o",
                    label=method,
                    color=method_colour(method),
                )
                algo = "original" if method == ORIGINAL else "improved"
                ax.plot(list(TABLE3), [TABLE3[d][algo][index] for d in TABLE3], "--", label=f"paper {algo}")
            ax.set(xlabel="points", ylabel=f"{column[:2]} ms", yscale="log", title=panel)
            ax.grid(alpha=0.3)
            if timed:  # a study without PF-Net has no times to plot
                ax.legend(fontsize=7)
        written.append(_save(fig, run / name))
    return written


def _speedup_figure(table, run: Path) -> Path:
    """Fig. 9: the measured and the paper's t1 and t3 speedups against density."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for column in ("t1 speedup", "t3 speedup", "paper t1 speedup", "paper t3 speedup"):
        ax.plot(
            table["density"],
            table[column],
            marker="o" if "paper" not in column else "x",
            linestyle="-" if "paper" not in column else "--",
            label=column,
        )
    ax.set(xlabel="points", ylabel="original / Cell-IFPS", title="Fig. 9: speedups")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, run / "fig9_speedups.png")


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def build_report(run: str | Path) -> Path:
    """Writes the tables, figures and report.md of the run folder; returns report.md's path."""
    run = Path(run)
    frame = _load(run)
    t2, t3, sp = table2(frame), table3(frame), speedups(frame)
    clear, by_occlusion = clearance_table(frame), clearance_table(frame, by="occlusion")
    for name, table in (
        ("table2", t2),
        ("table3", t3),
        ("speedups", sp),
        ("clearance", clear),
        ("clearance_by_occlusion", by_occlusion),
    ):
        table.to_csv(run / f"{name}.csv", index=False)
    figures = _figures(frame, run)
    targets = frame["target"].nunique()
    text = [
        "# occbench run report",
        "",
        f"{targets} targets in {frame['situation'].nunique()} situations, densities "
        f"{', '.join(str(d) for d in sorted(frame['density'].unique()))}; methods "
        f"{', '.join(sorted(m for m in frame['method'].unique() if m != 'ground_truth'))}.",
        "",
        "## Table 2: Pred->GT / GT->Pred (normalised units x 1000)",
        "",
        markdown_table(t2),
        "",
        "## Table 3: t1 / t2 / t3 (ms; t2 on one torch thread)",
        "",
        markdown_table(t3),
        "",
        "## Fig. 9: speedups of Cell-IFPS over PF-Net's original sampler",
        "",
        markdown_table(sp, "{:.1f}") if not sp.empty else "(needs both samplers)",
        "",
        "## Collision clearance (the paper's Fig. 1)",
        "",
        "Footprints are boxes fitted to each completed cloud (partial + prediction) from its points "
        "alone; passing paths 0.1 to 0.6 m inside and outside the true side, both sides. The "
        "errors are mean absolute ones, the biases the same errors signed (negative: the footprint "
        "comes out smaller than the car). The false-safe rate is the share of truly colliding "
        "paths that the cloud calls clear.",
        "",
        markdown_table(clear),
        "",
        "### By occlusion",
        "",
        markdown_table(by_occlusion),
        "",
        "## Figures",
        "",
        *[f"![{p.stem}]({p.name})" for p in figures],
        "",
    ]
    path = run / "report.md"
    path.write_text("\n".join(text))
    return path
