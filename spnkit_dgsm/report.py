"""Turn protocol results into ``report.md``, ``report.html`` and figures.

Figures (PNG, matplotlib Agg): normalised confusion matrices, pooled ROC curves,
generated prototype grid per class (polar images), completion examples (true,
masked, filled with the mask outlined), and training curves (mean training
log-likelihood per EM iteration, per fold).
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import numpy as np

from spnkit.io import atomic_open

from .selection import DEV_BASELINES, margin_table, selection_table

__all__ = ["draw_polar", "markdown_table", "to_jsonable", "write_report"]


def _atomic_write_text(path: Path, text: str) -> None:
    with atomic_open(path, "w") as fh:
        fh.write(text)


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path, dpi: int = 110) -> str:
    """Lay out, write and close a figure; returns its file name (for the report links)."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    _plt().close(fig)
    return path.name


def draw_polar(ax, grid: np.ndarray, mask: np.ndarray | None = None, title: str = "") -> None:
    """Draw a (21, 56) polar grid on a polar axis, outlining the masked view in red."""
    from .data import ANGLE_EDGES, RING_EDGES
    from .data.plots import plot_polar

    plot_polar(grid, ax=ax, title=title)
    if mask is not None and np.any(mask):
        theta = np.deg2rad(np.asarray(ANGLE_EDGES, dtype=float))
        r = np.asarray(RING_EDGES, dtype=float)
        cols = np.flatnonzero(np.asarray(mask).any(axis=0))
        t0, t1 = theta[cols.min()], theta[cols.max() + 1]
        for t in (t0, t1):
            ax.plot([t, t], [r[0], r[-1]], color="#e53935", lw=1.5)
        tt = np.linspace(t0, t1, 30)
        ax.plot(tt, np.full_like(tt, r[-1]), color="#e53935", lw=1.5)
        ax.plot(tt, np.full_like(tt, r[0]), color="#e53935", lw=1.5)


def _fig_confusions(summary: dict, out: Path) -> str:
    plt = _plt()
    classes = summary["classes"]
    items = list(summary["confusion"].items())
    fig, axes = plt.subplots(1, len(items), figsize=(3.6 * len(items), 3.4), squeeze=False)
    short = [c.replace("_", "\n") for c in classes]
    for ax, (name, cm) in zip(axes[0], items):
        cm = np.asarray(cm)
        ax.imshow(cm, cmap="Blues", vmin=0, vmax=1)
        for i in range(cm.shape[0]):
            for j in range(cm.shape[1]):
                ax.text(j, i, f"{cm[i, j]:.2f}", ha="center", va="center",
                        color="white" if cm[i, j] > 0.5 else "black", fontsize=8)
        ax.set_xticks(range(len(classes)), short, fontsize=7)
        ax.set_yticks(range(len(classes)), short, fontsize=7)
        ax.set_xlabel("predicted", fontsize=8)
        ax.set_ylabel("true", fontsize=8)
        ax.set_title(name, fontsize=9)
    return _save(fig, out / "confusion.png", dpi=110)


def _fig_roc(summary: dict, out: Path) -> str | None:
    if not summary["roc"]:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.5, 4.2))
    for name, r in summary["roc"].items():
        ax.plot(r["fpr"], r["tpr"], label=f"{name} (AUC {r['auc']:.3f})")
    ax.plot([0, 1], [0, 1], ls=":", color="grey")
    ax.set_xlabel("false positive rate (novel accepted)")
    ax.set_ylabel("true positive rate (known accepted)")
    ax.set_title("Novelty detection, pooled over folds", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    return _save(fig, out / "roc.png", dpi=110)


def _fig_generated(summary: dict, out: Path) -> str:
    plt = _plt()
    gen = summary["folds"][0]["generated"]
    classes = list(gen)
    fig, axes = plt.subplots(
        1, len(classes), figsize=(2.6 * len(classes), 2.8), subplot_kw={"projection": "polar"}
    )
    for ax, c in zip(np.atleast_1d(axes), classes):
        draw_polar(ax, np.asarray(gen[c]), title=c.replace("_", " "))
    fig.suptitle("MPE grid given each class (fold 1 model)", fontsize=9)
    return _save(fig, out / "generated.png", dpi=110)


def _fig_completions(summary: dict, out: Path) -> str:
    plt = _plt()
    ex = summary["folds"][0]["completion"]["examples"]
    n = len(ex)
    fig, axes = plt.subplots(
        n, 3, figsize=(7.2, 2.4 * n), subplot_kw={"projection": "polar"}, squeeze=False
    )
    for row, e in zip(axes, ex):
        true, filled, mask = (np.asarray(e[k]) for k in ("true", "filled", "mask"))
        masked = np.where(mask, -1, true)
        draw_polar(row[0], true, mask, f"{e['label'].replace('_', ' ')}: true")
        draw_polar(row[1], np.where(masked < 0, 0, masked), mask, "masked (grey)")
        draw_polar(row[2], filled, mask, f"filled ({100 * e['accuracy']:.0f}% of mask)")
    return _save(fig, out / "completions.png", dpi=100)


def _fig_training(summary: dict, out: Path) -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 3.4))
    for k, f in enumerate(summary["folds"]):
        h = f["history"]
        ax.plot(range(len(h)), h,
                label=f"fold {k + 1} (test floor {f.get('floor_name', f['floor'])})")
    ax.set_xlabel("EM iteration (mixture: mean over the ensemble members)")
    ax.set_ylabel("mean training log-likelihood")
    ax.legend(fontsize=7)
    return _save(fig, out / "training.png", dpi=110)


def _pct(m: float, s: float) -> str:
    if np.isnan(m):
        return "n/a"
    return f"{100 * m:.1f} ± {100 * s:.1f}"


PAPER_CLASSIFICATION_ROWS = {"dgsm_classification": ("DGSM (paper settings)", "DGSM"),
                             "svm_classification": ("SVM (geometric features) (test_floor)",)}
PAPER_NOVELTY_ROWS = {"dgsm_novelty_auc": ("DGSM (paper settings)", "DGSM"),
                      "ocsvm_novelty_auc": ("one-class SVM (geometric features) (test_floor)",)}
PAPER_COMPLETION_ROWS = {"dgsm_completion": ("DGSM (MPE, as in the paper)", "DGSM"),
                         "dcgan_completion": ("dcgan (cartesian)",)}
#: the paper's name of each reported row, for a "(not run)" row when ours is missing
PAPER_ROW_NAMES = {"dgsm_classification": "DGSM", "svm_classification": "SVM (geometric features)",
                   "dgsm_novelty_auc": "DGSM", "ocsvm_novelty_auc": "one-class SVM",
                   "dgsm_completion": "DGSM", "dcgan_completion": "DCGAN"}
DCGAN_MISSING = "DCGAN (not run: needs `pip install torch==2.13.0` and the plugin)"
DCGAN_NOT_ASKED = "DCGAN (not run: pass --with-gan)"


def _paper_value(key: str) -> str:
    from .paper import PAPER_RESULTS

    m, s = PAPER_RESULTS[key]
    text = f"{m:g}" if s is None else f"{m:g} ± {s:g}"
    return text + (" (edge-square mask)" if key == "dcgan_completion" else "")


def dcgan_installed() -> bool:
    from .baselines.registry import completion_baselines

    try:
        return "dcgan" in completion_baselines()
    except Exception:  # a broken plugin set-up: report the row as not run
        return False


def _paper_column(rows: dict, paper_rows: dict[str, tuple[str, ...]]) -> tuple[dict, list]:
    """({row key: paper value}, [(name, paper value) of paper rows we did not run])."""
    column, missing = {}, []
    for key, candidates in paper_rows.items():
        found = next((c for c in candidates if c in rows), None)
        if found is not None:
            column[found] = _paper_value(key)
        elif key == "dcgan_completion":
            missing.append((DCGAN_NOT_ASKED if dcgan_installed() else DCGAN_MISSING,
                            _paper_value(key)))
        else:
            missing.append((f"{PAPER_ROW_NAMES[key]} (not run)", _paper_value(key)))
    return column, missing


def _how(summary: dict, table: str, key: str) -> str:
    return summary.get("how_chosen", {}).get(table, {}).get(key, "")


def _classification_rows(summary: dict) -> list[list[str]]:
    rows = [["method", "classification rate % (mean per-class recall, the paper's metric)",
             "plain rate % (fraction correct)", "paper", "how chosen", "notes"]]
    paper, missing = _paper_column(summary["classification"], PAPER_CLASSIFICATION_ROWS)
    plain = summary.get("classification_accuracy", {})
    for k, (m, s, _v) in summary["classification"].items():
        pm, ps = plain.get(k, (float("nan"), float("nan")))[:2]
        rows.append([k, _pct(m, s), _pct(pm, ps), paper.get(k, ""),
                     _how(summary, "classification", k),
                     summary["notes"]["classification"].get(k, "")])
    rows += [[name, "", "", value, "paper", ""] for name, value in missing]
    return rows


def _tables(summary: dict) -> dict[str, list[list[str]]]:
    cls = _classification_rows(summary)
    nov = [["method", "AUC (mean ± std over folds)", "pooled AUC", "paper", "how chosen", "notes"]]
    paper, missing = _paper_column(summary["novelty"], PAPER_NOVELTY_ROWS)
    for k, (m, s, _v) in summary["novelty"].items():
        pooled = summary["roc"].get(k, {}).get("auc")
        nov.append([
            k,
            "n/a" if np.isnan(m) else f"{m:.3f} ± {s:.3f}",
            "" if pooled is None else f"{pooled:.3f}",
            paper.get(k, ""),
            _how(summary, "novelty", k),
            summary["notes"]["novelty"].get(k, ""),
        ])
    nov += [[name, "", "", value, "paper", ""] for name, value in missing]
    cmp_ = [["method", "masked cells correct % (mean ± std)", "ms per completion", "paper",
             "how chosen", "notes"]]
    paper, missing = _paper_column(summary["completion"], PAPER_COMPLETION_ROWS)
    for k, (m, s, _v) in summary["completion"].items():
        t = summary["completion_seconds"].get(k)
        cmp_.append([
            k, _pct(m, s), "" if t is None else f"{1000 * t:.2f}", paper.get(k, ""),
            _how(summary, "completion", k), summary["notes"]["completion"].get(k, ""),
        ])
    cmp_ += [[name, "", "", value, "paper", ""] for name, value in missing]
    out = {"classification": cls, "novelty": nov, "completion": cmp_}
    if summary.get("turned"):
        out["turned"] = _turned_rows(summary)
    return out


def _turned_rows(summary: dict) -> list[list[str]]:
    """Each method on the turned building, next to its rate on the aligned building's
    folds with the same test floors (the main table's first folds)."""
    t = summary["turned"]
    n = len(t["floors"])
    aligned = summary.get("classification", {})
    aligned_floors = [f.get("floor") for f in summary.get("folds", [])][:n]
    if aligned_floors != list(t["floors"]):  # the main table's first folds are not these
        aligned = {}
    rows = [["method", "classification rate % (mean per-class recall)",
             "aligned frames, same folds %", "plain rate % (fraction correct)", "how chosen"]]
    for k, (m, s, _v) in t["classification"].items():
        pm, ps = t["classification_accuracy"].get(k, (float("nan"), float("nan")))[:2]
        same = aligned.get(k, (0, 0, []))[2][:n]
        ref = _pct(float(np.mean(same)), float(np.std(same))) if len(same) == n else "n/a"
        rows.append([k, _pct(m, s), ref, _pct(pm, ps), t["how_chosen"].get(k, "")])
    return rows


def _turned_text(summary: dict) -> str:
    t = summary["turned"]
    inv = (" DGSM() is exactly invariant to the augmentation's 180-degree turn and mirror "
           "images (`invariant=True`, chosen on the development buildings), and it orders "
           "each grid's training copies canonically, so on turned floors it is the same "
           "model with the same answers as on aligned ones." if t.get("invariant") else "")
    return (f"The same protocol on the building with the floors' map frames turned "
            f"(degrees per floor: {t['floor_turns_deg']}; the simulator option "
            f"`floor_turns=\"turned\"`); to keep "
            f"`reproduce` short it runs only the folds with test floors {t['floors']}, and only "
            f"DGSM (current defaults) and the classification baselines "
            f"({t['seconds']:.0f} s). The column \"aligned frames, same folds\" is each "
            f"method on the aligned building's folds with the same test floors.{inv}")


def _md_turned(summary: dict, tables: dict) -> list[str]:
    if "turned" not in tables:
        return []
    return ["## Turned frames (robustness)", _turned_text(summary), "",
            markdown_table(tables["turned"]), ""]


_INTRO_TEXT = (
    "One DGSM per fold (leave one floor out), trained once and used for all four experiments. "
    "DGSM() is the bagged-mixture architecture (per class, an ensemble of mixtures of "
    "factorised components whose inner rings are sums over each component's local "
    "patterns; soft EM; exactly invariant to the 180-degree turn and the mirror image; "
    "chosen on the development buildings); the \"paper "
    "settings\" rows are the authors' dense random views trained with hard EM.")
_SELECTION_TEXT = (
    "Simulator seed 1 (never this report's evaluation building), aligned floors, 4 "
    "leave-one-floor-out folds, this report's fold code and masks; means over the folds. "
    "`python benchmarks/select_dgsm.py --variants NAME,...` reruns a row "
    "(spnkit_dgsm/selection.py keeps the record).")
_MARGIN_TEXT = (
    "The default against each building's best classification baseline row on five "
    "development buildings (simulator seeds 1-5, same protocol; "
    "`python benchmarks/select_dgsm.py --variants mix12x6-cpat2 --seeds 1,2,3,4,5 --baselines`; "
    "the baselines' seeds follow the report's, so seed 1's MLP reads 84.5 here and 85.2 "
    "above, the spread of its random initialisation):")


def markdown_table(rows: list[list[str]]) -> str:
    """A Markdown table from rows of cells (header first)."""
    head = "| " + " | ".join(rows[0]) + " |"
    sep = "|" + "|".join("---" for _ in rows[0]) + "|"
    body = ["| " + " | ".join(r) + " |" for r in rows[1:]]
    return "\n".join([head, sep, *body])


def _html_table(rows: list[list[str]]) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in rows[0])
    b = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows[1:]
    )
    return f"<table><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table>"


def write_report(summary: dict[str, Any], out_dir: str | Path, context: dict[str, Any] | None = None) -> Path:
    """Write report.md, report.html, results.json and figures into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    context = context or {}
    figs = {
        "Normalised confusion matrices (summed over folds)": _fig_confusions(summary, out),
        "Novelty ROC curves": _fig_roc(summary, out),
        "Generated prototypes (MPE given the class)": _fig_generated(summary, out),
        "Completion examples (mask outlined in red)": _fig_completions(summary, out),
        "Training curves": _fig_training(summary, out),
    }
    figs = {k: v for k, v in figs.items() if v}
    tables = _tables(summary)
    folds = summary["folds"]
    fold_rows = [["fold", "test floor", "train", "test", "novel", "DGSM fit s", "EM iters (hard + soft)",
                  "class. rate %", "AUC", "completion %", "paper-settings fit s (hard EM iters)"]]
    for k, f in enumerate(folds):
        auc = f["novelty"]["auc"]
        paper = f.get("paper")
        fold_rows.append([
            str(k + 1), str(f.get("floor_name", f["floor"])), str(f["n_train"]), str(f["n_test"]),
            str(f["n_novel"]),
            f"{f['fit_seconds']:.1f}",
            f"{f['n_hard_iter']} + {max(len(f['history']) - 1 - f['n_hard_iter'], 0)}",
            f"{100 * f['classification_rate']:.1f}", "n/a" if auc is None else f"{auc:.3f}",
            f"{100 * f['completion']['accuracy']:.1f}",
            f"{paper['fit_seconds']:.1f} ({paper['n_hard_iter']})" if paper else "not run",
        ])
    online = [
        f"- classification + novelty: {1000 * np.median([f['seconds_per_classification'] for f in folds]):.2f} ms per grid (batched, median over folds)",
        f"- completion: {1000 * summary['completion_seconds']['DGSM']:.2f} ms per grid (batched)",
    ]
    thr = [
        f"- fold {k + 1}: threshold {f['novelty']['threshold']:.1f} (5% quantile of training log P(x)); "
        f"accepts {100 * f['novelty']['threshold_tpr']:.0f}% of known test places"
        + (f", rejects {100 * f['novelty']['threshold_tnr']:.0f}% of novel ones" if f['novelty']['threshold_tnr'] is not None else "")
        for k, f in enumerate(folds)
    ]
    ctx_lines = [f"- {k}: {v}" for k, v in context.items()]
    md = [
        "# DGSM reproduction report",
        "",
        _INTRO_TEXT,
        "",
        *ctx_lines,
        f"- total protocol time: {summary['seconds']:.0f} s",
        "",
        "## Semantic place classification",
        markdown_table(tables["classification"]),
        "",
        "## Novelty detection",
        markdown_table(tables["novelty"]),
        "",
        "Thresholds for online use (chosen on training data only):",
        *thr,
        "",
        "## Completion of a masked 90-degree view",
        markdown_table(tables["completion"]),
        "",
        *_md_turned(summary, tables),
        "## How DGSM() was chosen (development buildings; see the last row's decision)",
        _SELECTION_TEXT,
        "",
        markdown_table(selection_table()),
        "",
        f"Best baselines on the same folds: {DEV_BASELINES}.",
        "",
        _MARGIN_TEXT,
        "",
        markdown_table(margin_table()),
        "",
        "## Per fold",
        markdown_table(fold_rows),
        "",
        "## Timing of the DGSM queries",
        *online,
        "",
        "## Figures",
        *[f"### {k}\n![{k}]({v})\n" for k, v in figs.items()],
    ]
    md_text = "\n".join(md) + "\n"
    _atomic_write_text(out / "report.md", md_text)
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px;"
        "font-size:14px}th{background:#f4f4f4}img{max-width:100%}"
    )
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>DGSM report</title><style>{style}</style></head><body>",
        "<h1>DGSM reproduction report</h1>",
        f"<p>{html.escape(_INTRO_TEXT)}</p>",
        "<ul>" + "".join(f"<li>{html.escape(f'{k}: {v}')}</li>" for k, v in context.items())
        + f"<li>total protocol time: {summary['seconds']:.0f} s</li></ul>",
        "<h2>Semantic place classification</h2>", _html_table(tables["classification"]),
        "<h2>Novelty detection</h2>", _html_table(tables["novelty"]),
        "<ul>" + "".join(f"<li>{html.escape(t[2:])}</li>" for t in thr) + "</ul>",
        "<h2>Completion of a masked 90-degree view</h2>", _html_table(tables["completion"]),
        *([f"<h2>Turned frames (robustness)</h2><p>{html.escape(_turned_text(summary))}</p>",
           _html_table(tables["turned"])] if "turned" in tables else []),
        "<h2>How DGSM() was chosen (development buildings; see the last row's decision)</h2>",
        f"<p>{html.escape(_SELECTION_TEXT)}</p>", _html_table(selection_table()),
        f"<p>Best baselines on the same folds: {html.escape(DEV_BASELINES)}.</p>",
        f"<p>{html.escape(_MARGIN_TEXT)}</p>", _html_table(margin_table()),
        "<h2>Per fold</h2>", _html_table(fold_rows),
        "<h2>Timing</h2><ul>" + "".join(f"<li>{html.escape(t[2:])}</li>" for t in online) + "</ul>",
        "<h2>Figures</h2>",
        *[f"<h3>{html.escape(k)}</h3><img src='{v}' alt='{html.escape(k)}'>" for k, v in figs.items()],
        "</body></html>",
    ]
    _atomic_write_text(out / "report.html", "\n".join(parts))
    _atomic_write_text(out / "results.json", json.dumps(to_jsonable(summary), indent=1))
    return out / "report.md"


def to_jsonable(obj: Any, max_array: int | None = None) -> Any:
    """Nested dicts/lists/arrays/numpy scalars as plain JSON values.

    ``max_array``: arrays with more elements are summarised as ``"array(shape) dtype"``.
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v, max_array) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v, max_array) for v in obj]
    if isinstance(obj, np.ndarray):
        if max_array is not None and obj.size > max_array:
            return f"array{obj.shape} {obj.dtype}"
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return obj
