"""The reproduce report: one self-contained HTML file (figures embedded, no scripts, no network) from a summary.

:func:`write_report` reads the figures from the output folder and embeds them as ``data:`` URIs, so
``report.html`` opens offline in any browser, on its own. It reads like a report: first the findings in plain
words (what the paper gets wrong, what the physical Strandbeest leg does, how far the paper's numbers hold in its
own assembly mode, the two assembly modes side by side), then the paper-vs-linkwear table with a verdict per
claim, then the run's settings, seeds, versions and timing, and last every figure and every table (with links to
their CSV, Markdown and LaTeX files beside the report)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

from ..files import write_text
from ..studies.paper_findings import paper_errors, paper_mode_statements
from .companion import section as companion_section
from .latex import Table, format_cell, to_html

VERDICT_CLASS = {"reproduced": "ok", "close": "close", "not reproduced": "bad", "paper is wrong": "wrong"}
MIME = {".png": "image/png", ".gif": "image/gif"}
MODE_TITLES = {"paper": "the paper's assembly mode", "strandbeest": "the physical Strandbeest leg"}

CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif; margin: 0 auto; max-width: 1250px;
       padding: 0 1.5em 3em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; margin-top: 1em; } h2 { border-bottom: 2px solid #ddd; padding-bottom: .2em; margin-top: 2em; }
h3 { margin-top: 1.5em; }
table { border-collapse: collapse; margin: .6em 0 1.2em; font-size: .86em; }
caption { text-align: left; font-weight: 600; padding: .3em 0; }
th, td { border: 1px solid #ccc; padding: .25em .5em; vertical-align: top; }
th { background: #f3f3f3; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
.ok { background: #e3f4e3; } .close { background: #fff5d6; } .bad { background: #fde2e1; }
.wrong { background: #e8e1fb; }
.small { font-size: .85em; color: #555; } .note { font-size: .85em; color: #555; margin: .1em 0 1em; }
figure { margin: 1em 0 2em; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: .9em; color: #333; margin-top: .3em; }
.pair { display: grid; grid-template-columns: 1fr 1fr; gap: 1em; }
.counts span { display: inline-block; padding: .2em .6em; margin-right: .5em; border-radius: .3em; }
nav ul { columns: 2; } code { background: #f5f5f5; padding: 0 .2em; }
.notice { background: #eef3fb; border-left: 4px solid #7a9cc6; padding: .4em .8em; }
.findings li { margin-bottom: .45em; }
.scroll { overflow-x: auto; }
"""


# ---------------------------------------------------------------------------------------------- helpers
def _esc(text) -> str:
    return html.escape(str(text))


def data_uri(path) -> str:
    """A ``data:`` URI of an image file (PNG or GIF)."""
    path = Path(path)
    mime = MIME.get(path.suffix.lower(), "application/octet-stream")
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def _img(path, alt: str) -> str:
    return f'<img src="{data_uri(path)}" alt="{_esc(alt)}">'


def value_text(value, spec: str) -> str:
    """A claim value as text: lists in brackets, numbers with ``spec``, booleans yes/no, None as a dash."""
    if isinstance(value, list):
        return "[" + ", ".join(value_text(v, spec) for v in value) + "]"
    return format_cell(value, spec)


def _kv_table(rows: list, caption: str = "") -> str:
    body = "".join(f"<tr><th>{_esc(k)}</th><td>{_esc(v)}</td></tr>" for k, v in rows)
    cap = f"<caption>{_esc(caption)}</caption>" if caption else ""
    return f"<table>{cap}{body}</table>"


# --------------------------------------------------------------------------------------------- sections
def _run_section(summary: dict) -> str:
    t, ex = summary["timing"], summary["executor"]
    settings = [(k, v) for k, v in summary["settings"].items()]
    versions = [(k, v) for k, v in summary["versions"].items()]
    run = [
        ("settings", "quick (small settings for a first look)" if summary["quick"] else "the paper's full settings"),
        ("executor", f"{ex['backend']}, {ex['workers']} worker(s), chunk size {ex['chunk_size']}"),
        ("compute time of all stages", f"{t['compute_s']:.1f} s"),
        (
            "wall time of this invocation",
            f"{t['this_invocation_wall_s']:.1f} s" + (" (resumed: earlier stages reused)" if t["resumed"] else ""),
        ),
        ("finished at", t["finished_at"]),
        ("base seed", summary["seeds"]["base"]),
    ]
    seeds = []
    for mode in summary["modes"]:
        s = summary["seeds"][mode]
        seeds.append((f"{mode}: optimisation", f"runs {s['optimize']['runs']}, random {s['optimize']['random']}"))
        seeds += [
            (f"{mode}: Sobol ({p})", f"sample {v['sample_seed']}, analyse {v['analyze_seed']}")
            for p, v in s["sobol"].items()
        ]
        seeds += [(f"{mode}: tolerance ({k})", f"levels {v['level_seeds']}") for k, v in s["tolerance"].items()]
    return (
        "<h2 id='run'>Settings, seeds and versions</h2><div class='pair'><div>"
        + _kv_table(run, "run")
        + _kv_table(seeds, "seeds")
        + _kv_table(versions, "versions")
        + "</div><div>"
        + _kv_table(settings, "recipe settings")
        + "</div></div>"
    )


def _counts(summary: dict) -> str:
    parts = [f"<span class='{VERDICT_CLASS[v]}'>{_esc(v)}: {n}</span>" for v, n in summary["verdict_counts"].items()]
    return f"<p class='counts'>{''.join(parts)}</p>"


def _claim_row(e: dict) -> str:
    spec = e["format"]
    diff_spec = spec if spec.endswith("%") else "+.3g"
    note = f"<div class='small'>{_esc(e['note'])}</div>" if e.get("note") else ""
    problem = f"<div class='small'><b>Known problem:</b> {_esc(e['problem'])}</div>" if e.get("problem") else ""
    pd = e.get("paper_design")
    pd_cells = "<td></td><td></td>"
    if pd:
        pd_cells = (
            f"<td class='num'>{_esc(value_text(pd['linkwear'], spec))}</td>"
            f"<td class='{VERDICT_CLASS[pd['verdict']]}'>{_esc(pd['verdict'])}</td>"
        )
    unit = "" if e["unit"] == "-" else f" <span class='small'>[{_esc(e['unit'])}]</span>"
    return (
        f"<tr><td>{_esc(e['claim'])}{unit}<div class='small'>{_esc(e['source'])}</div>{note}{problem}</td>"
        f"<td class='num'>{_esc(value_text(e['paper'], spec))}</td>"
        f"<td class='num'>{_esc(value_text(e['linkwear'], spec))}</td>"
        f"<td class='num'>{_esc(value_text(e['difference'], diff_spec))}</td>"
        f"<td class='{VERDICT_CLASS[e['verdict']]}'>{_esc(e['verdict'])}</td>{pd_cells}"
        f"<td class='num'>{_esc(value_text(e['strandbeest']['linkwear'], spec))}</td></tr>"
    )


def _claims_section(summary: dict) -> str:
    head = (
        "<tr><th>claim (where in the paper)</th><th>paper</th><th>linkwear</th><th>difference</th><th>verdict</th>"
        "<th>paper's lengths, evaluated by linkwear</th><th>verdict</th><th>physical leg (strandbeest mode)</th>"
        "</tr>"
    )
    rows = "".join(_claim_row(e) for e in summary["claims"])
    intro = (
        "<p>Each number the paper states, beside linkwear's value in the paper's assembly mode. For the optimised "
        "design, <b>linkwear</b> is linkwear's own optimisation (its representative: the minimum-wear front design "
        "with a gait error no worse than Jansen's), so it differs from the paper's design; the next columns give the "
        "paper's printed lengths evaluated by linkwear. Verdicts: <i>reproduced</i> within the stated tolerance "
        "(about the paper's printed precision), <i>close</i> within a wider band, <i>not reproduced</i> (the gap "
        "is the difference), <i>paper is wrong</i> where the model specification documents a problem in the claim. "
        "The last column is the same quantity for the physical leg, about which the paper makes no claim.</p>"
    )
    return (
        f"<h2 id='claims'>Paper vs linkwear, claim by claim</h2>{intro}{_counts(summary)}<div class='scroll'>"
        f"<table><thead>{head}</thead><tbody>{rows}</tbody></table></div>"
    )


def _modes_table(findings: dict) -> str:
    modes = findings["assembly_modes"]
    keys = (
        ("foot at θ = 0 [mm]", lambda m: ", ".join(f"{v:.3f}" for v in m["foot_theta0_mm"])),
        ("duty", lambda m: f"{m['jansen']['duty']:.3f}"),
        ("step [mm]", lambda m: f"{m['jansen']['step_mm']:.1f}"),
        ("clearance [mm]", lambda m: f"{m['jansen']['clearance_mm']:.1f}"),
        ("flatness", lambda m: f"{m['jansen']['flatness']:.4f}"),
        ("ripple", lambda m: f"{m['jansen']['ripple']:.4f}"),
        ("total wear [1e-15 m³]", lambda m: f"{m['jansen']['wear_total_1e15_m3']:.2f}"),
        ("crank bearing share of wear", lambda m: f"{100 * m['jansen']['crank_share']:.1f} %"),
        ("the paper's optimised lengths assemble", lambda m: "yes" if m["paper_design_assembles"] else "no"),
    )
    head = "<tr><th></th>" + "".join(f"<th>mode '{_esc(m)}'</th>" for m in modes) + "</tr>"
    body = "".join(
        f"<tr><th>{_esc(k)}</th>" + "".join(f"<td class='num'>{_esc(f(v))}</td>" for v in modes.values()) + "</tr>"
        for k, f in keys
    )
    return f"<table><caption>Jansen's holy numbers in both assembly modes</caption>{head}{body}</table>"


def _modes_section(summary: dict, out: Path, mode_figures, gif: str) -> str:
    text = (
        "<p>The same link lengths close in several ways (each circle intersection has two branches): the "
        "assembly modes. Jansen's holy numbers in each mode:</p>"
    )
    figs = "".join(_figure(out / "figures" / f"{stem}.png", caption) for stem, caption in mode_figures)
    figs += _figure(out / "figures" / gif, "One crank revolution of Jansen's holy numbers in both assembly modes")
    return f"<h3 id='modes'>The two assembly modes</h3>{text}{_modes_table(summary['findings'])}{figs}"


def _physical_section(summary: dict) -> str:
    items = "".join(f"<li>{_esc(t)}</li>" for t in summary["findings"]["physical_leg"])
    claims = [e for e in summary["claims"] if e["id"] in _HEADLINE]
    rows = "".join(
        f"<tr><td>{_esc(e['claim'])}</td><td class='num'>{_esc(value_text(e['paper'], e['format']))}</td>"
        f"<td class='num'>{_esc(value_text(e['linkwear'], e['format']))}</td>"
        f"<td class='num'>{_esc(value_text(e['strandbeest']['linkwear'], e['format']))}</td></tr>"
        for e in claims
    )
    table = (
        "<table><caption>The paper's headline claims, in both legs</caption><tr><th>claim</th><th>paper</th>"
        f"<th>linkwear, paper's mode</th><th>linkwear, physical leg</th></tr>{rows}</table>"
    )
    return f"<h3 id='physical'>What the physical Strandbeest leg does</h3><ul class='findings'>{items}</ul>{table}"


def _findings_section(summary: dict, out: Path, mode_figures, gif: str) -> str:
    """The findings in plain words, from the judged claims and the stage results; first in the report."""
    wrong = paper_errors(summary["claims"], summary["findings"])
    own = paper_mode_statements(summary["claims"])
    wrong_items = "".join(f"<li>{_esc(t)}</li>" for t in wrong) or "<li>Nothing: no claim is judged wrong.</li>"
    own_items = "".join(f"<li>{_esc(t)}</li>" for t in own)
    return (
        "<section><h2 id='findings'>Findings</h2>"
        f"<h3 id='wrong'>What the paper gets wrong</h3><ul class='findings'>{wrong_items}</ul>"
        f"{_physical_section(summary)}"
        f"<h3 id='own-mode'>The paper's numbers in its own assembly mode</h3><ul class='findings'>{own_items}</ul>"
        f"{_modes_section(summary, out, mode_figures, gif)}</section>"
    )


_HEADLINE = (
    "jansen_duty",
    "jansen_step",
    "jansen_wear_total",
    "crank_share",
    "dominated",
    "front_size",
    "r_wear",
    "r_flat",
    "r_vrip",
    "r_step",
    "r_clear",
    "r_link",
    "r_envelope",
    "tol_feasible_1",
    "tol_mean_1",
    "sobol_top",
    "elasticity_reducing",
    "k_assembly",
)


def _figure(path: Path, caption: str) -> str:
    if not path.is_file():
        return f"<p class='bad'>missing figure {_esc(path.name)}</p>"
    return f"<figure>{_img(path, caption)}<figcaption>{_esc(caption)}</figcaption></figure>"


def _figures_section(out: Path, figures, modes) -> str:
    parts = [
        "<h2 id='figures'>Figures</h2><p>Every figure of the paper, in both assembly modes; each is also in "
        "<code>figures/</code> as PNG and PDF.</p>"
    ]
    for stem, caption, label in figures:
        parts.append(
            f"<h3 id='fig-{_esc(stem)}'>{_esc(caption.split(':')[0])} <span class='small'>(the paper's "
            f"{_esc(label)})</span></h3>"
        )
        for mode in modes:
            parts.append(
                _figure(
                    out / "figures" / f"{stem}-{mode}.png",
                    f"{caption} — {MODE_TITLES.get(mode, mode)} (figures/{stem}-{mode}.png, .pdf)",
                )
            )
    return "".join(parts)


def _tables_section(tables: list) -> str:
    parts = [
        "<h2 id='tables'>Tables</h2><p>Every table of the paper, with the paper's values and the difference "
        "beside linkwear's; each is also in <code>tables/</code> as CSV, Markdown and LaTeX (booktabs).</p>"
    ]
    for table in tables:
        links = " ".join(f"<a href='tables/{_esc(table.name)}.{ext}'>{ext}</a>" for ext in ("csv", "md", "tex"))
        parts.append(
            f"<div class='scroll'>{to_html(table, classes=VERDICT_CLASS)}</div><p class='small'>files: {links}</p>"
        )
    return "".join(parts)


def _contents(figures) -> str:
    items = [
        ("findings", "Findings"),
        ("wrong", "What the paper gets wrong"),
        ("physical", "What the physical Strandbeest leg does"),
        ("modes", "The two assembly modes"),
        ("claims", "Paper vs linkwear, claim by claim"),
        ("companion", "Beyond the paper: the companion clearance study"),
        ("run", "Settings, seeds and versions"),
        ("figures", "Figures"),
        ("tables", "Tables"),
    ]
    return "<nav><ul>" + "".join(f"<li><a href='#{a}'>{_esc(t)}</a></li>" for a, t in items) + "</ul></nav>"


# ----------------------------------------------------------------------------------------------- report
def render_report(summary: dict, tables: list, out, *, figures, mode_figures, gif: str, modes) -> str:
    """The whole report as one HTML string (figures read from ``out/figures`` and embedded).

    Parameters
    ----------
    summary : dict, the ``summary.json`` record of :func:`linkwear.report.paper.build_summary`
    tables : list of :class:`~linkwear.report.latex.Table`
    out : path, the output folder holding ``figures/``
    figures : sequence of (stem, caption, paper label), one figure per mode each
    mode_figures : sequence of (stem, caption)
    gif : str, the animation's file name in ``figures/``
    modes : sequence of str
    """
    out = Path(out)
    counts = summary["verdict_counts"]
    lead = (
        f"<p>Every figure and table of J. Wang's <i>Durability-Aware Multi-Objective Optimization of the Jansen "
        f"Linkage</i>, regenerated from scratch by linkwear {_esc(summary['linkwear_version'])}, beside the "
        f"paper's own numbers: of {len(summary['claims'])} claims, {counts['reproduced']} reproduced, "
        f"{counts['close']} close, {counts['not reproduced']} not reproduced, and {counts['paper is wrong']} "
        "where the paper is wrong.</p>"
    )
    if summary["quick"]:
        lead += (
            "<p class='notice'><b>Quick settings</b> (coarse crank-angle grid, tiny optimisation and samples): "
            "a first look at every output, not a reproduction. Run <code>linkwear reproduce</code> without "
            "<code>--quick</code> for the paper's settings.</p>"
        )
    body = [
        f"<h1>{_esc(summary['title'])}</h1>",
        lead,
        _contents(figures),
        _findings_section(summary, out, mode_figures, gif),
        _claims_section(summary),
        companion_section(summary, out, _figure) if "companion" in summary else "",
        _run_section(summary),
        _figures_section(out, figures, modes),
        _tables_section(tables),
    ]
    return (
        f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><meta name='viewport' "
        f"content='width=device-width, initial-scale=1'><title>{_esc(summary['title'])}</title>"
        f"<style>{CSS}</style></head><body>{''.join(body)}<footer class='small'><p>Generated by "
        f"<code>linkwear reproduce</code>; summary.json holds the same comparisons in machine-readable form."
        f"</p></footer></body></html>\n"
    )


def write_report(path, summary: dict, tables: list, out, **kwargs) -> Path:
    """Write :func:`render_report` to ``path`` atomically; returns the path."""
    write_text(path, render_report(summary, tables, out, **kwargs))
    return Path(path)


__all__ = ["Table", "data_uri", "render_report", "value_text", "write_report"]
