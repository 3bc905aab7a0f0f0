"""``FOLDER/index.html``: a folder of runs (a sweep, a comparison, a benchmark) on one page.

Generic over any folder: its tables (the ``*.md`` and ``*.csv`` files in it) first, then every run
folder below it (any folder holding a ``summary.json``) with its outcome and links to its figures.
No matplotlib here: the page only links the figures ``plot``/``animate`` made.
"""

from __future__ import annotations

import html
import json
import logging
from pathlib import Path

import pandas as pd

from udmc_sumo.experiments.run_folder import (
    OVERVIEW_FILE,
    REPLAY_FILE,
    REPLAY_VIDEO_FILE,
    SUMMARY_FILE,
    write_text_atomic,
)

log = logging.getLogger(__name__)

INDEX_FILE = "index.html"
_STYLE = ("body{font-family:sans-serif;margin:2em;max-width:1700px}"
          "table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #ccc;"
          "padding:2px 6px}pre{background:#f6f6f6;padding:1em;overflow-x:auto}"
          "img{max-width:100%;border:1px solid #ccc}.run{margin:1.5em 0}")


def _table(path: Path) -> str:
    name = html.escape(path.name)
    if path.suffix == ".csv":
        try:
            body = pd.read_csv(path).to_html(index=False, na_rep="", border=0)
        except (OSError, ValueError, pd.errors.ParserError) as exc:
            body = f"<p>cannot read: {html.escape(str(exc))}</p>"
    else:
        body = f"<pre>{html.escape(path.read_text(encoding='utf-8', errors='replace'))}</pre>"
    return f'<h3><a href="{name}">{name}</a></h3>\n{body}'


def _outcome(run: Path) -> str:
    try:
        s = json.loads((run / SUMMARY_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        return f"summary unreadable ({exc})"
    return (f"{s.get('scenario')} / {s.get('driver')} / seed {s.get('seed')}: "
            f"{s.get('end_reason')} at {s.get('sim_time_s')} s, "
            f"{s.get('collisions', '?')} collision(s), "
            f"{s.get('rule_violations', '?')} rule violation(s)")


def _run(folder: Path, run: Path) -> str:
    rel = run.relative_to(folder).as_posix()
    href = "" if rel == "." else f"{rel}/"
    parts = [f'<div class="run"><h3><a href="{html.escape(href or "./")}">'
             f"{html.escape(rel)}</a></h3><p>{html.escape(_outcome(run))}</p>"]
    links = [f'<a href="{html.escape(href + name)}">{name}</a>'
             for name in (OVERVIEW_FILE, REPLAY_FILE, REPLAY_VIDEO_FILE) if (run / name).is_file()]
    if links:
        parts.append("<p>" + " &middot; ".join(links) + "</p>")
    else:
        parts.append(f"<p>no figures yet (udmc-sumo plot {html.escape(str(run))})</p>")
    if (run / OVERVIEW_FILE).is_file():
        src = html.escape(href + OVERVIEW_FILE)
        parts.append(f'<a href="{src}"><img src="{src}" alt="overview of {html.escape(rel)}" '
                     'loading="lazy"></a>')
    parts.append("</div>")
    return "\n".join(parts)


def write_index(folder: Path) -> Path:
    """Write ``folder/index.html`` over the tables and run folders in ``folder``."""
    folder = Path(folder)
    if not folder.is_dir():
        raise NotADirectoryError(f"{folder}: not a folder")
    tables = sorted(p for p in folder.iterdir()
                    if p.is_file() and p.suffix in (".md", ".csv"))
    runs = sorted(p.parent for p in folder.rglob(SUMMARY_FILE))
    title = html.escape(folder.resolve().name)
    body = [f"<h1>{title}</h1>"]
    if tables:
        body += ["<h2>Tables</h2>", *(_table(p) for p in tables)]
    body.append(f"<h2>Runs ({len(runs)})</h2>")
    body += [_run(folder, r) for r in runs] or ["<p>no run folders here</p>"]
    page = (f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{title}</title>"
            f"<style>{_STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")
    path = folder / INDEX_FILE
    write_text_atomic(path, page)
    log.info("wrote %s (%d tables, %d runs)", path, len(tables), len(runs))
    return path
