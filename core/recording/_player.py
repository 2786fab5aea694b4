"""The player page's marked timeline: the recording's spans (trajectory components, a plan's actions)
drawn as coloured stretches over viser's playback bar in the self-contained player pages
(:func:`tooluse.core.recording.viewer.export_html`).

viser's static client has its own playback bar (a slider and a time box) and no way to mark it; the
strip here is laid over it, aligned with the slider's track. A click on a stretch (or its label)
seeks the playback to the stretch's start, by typing its time into viser's time box, which pauses
the playback there. Labels that would overlap go on further rows (up to :data:`ROWS`); a label that
still has no room is left out, its stretch keeps it as a tooltip.
"""

from __future__ import annotations

import html
import json

from ._document import Recording

#: the components' colours on the timeline; other labels (a plan's actions) take :data:`PALETTE` in turn
COMPONENT_COLOURS = {"preparation": "#7b8fa6", "contact": "#e8891c", "functional": "#2e9e4f", "finishing": "#8e5cc4",
                     "settle": "#b0b0b0"}
PALETTE = ("#3b7dd8", "#e8891c", "#2e9e4f", "#c4455c", "#8e5cc4", "#1aa3a3", "#a6781c")
#: rows of labels above the bar
ROWS = 3

_SCRIPT = """
(function () {
  const spans = %(spans)s, duration = %(duration)s, rows = %(rows)d;
  const strip = document.getElementById("tooluse-timeline");
  function timeBox() { return document.querySelector("input.mantine-NumberInput-input"); }
  function track() {
    const box = timeBox(); if (!box) return null;
    const bar = box.closest(".mantine-Paper-root");
    return bar ? bar.querySelector(".mantine-Slider-track") || bar.querySelector(".mantine-Slider-root") : null;
  }
  window.tooluseSeek = function (t) {  // what a click on a mark does: viser's time box, typed into
    const box = timeBox(); if (!box) return false;
    const set = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
    box.focus(); set.call(box, String(t)); box.dispatchEvent(new Event("input", {bubbles: true})); box.blur();
    return true;
  };
  window.toolusePlayerTime = function () { const box = timeBox(); return box ? parseFloat(box.value) : null; };
  function build() {
    const tr = track(); if (!tr) return false;
    const r = tr.getBoundingClientRect(), bar = tr.closest(".mantine-Paper-root").getBoundingClientRect();
    if (r.width < 10) return false;
    strip.style.left = r.left + "px"; strip.style.width = r.width + "px";
    strip.style.bottom = (window.innerHeight - bar.top) + "px"; strip.style.display = "block";
    strip.innerHTML = "";
    const ends = new Array(rows).fill(-Infinity);
    spans.forEach(function (s, i) {
      const x0 = r.width * s.t0 / duration, x1 = Math.max(x0 + 2, r.width * s.t1 / duration);
      const seg = document.createElement("div");
      seg.className = "tooluse-mark"; seg.dataset.t0 = s.t0; seg.dataset.label = s.label; seg.title = s.title;
      seg.style.cssText = "position:absolute;bottom:0;height:6px;cursor:pointer;pointer-events:auto;left:" + x0 + "px;width:" +
        (x1 - x0) + "px;background:" + s.colour + ";border-left:1px solid #fff";
      seg.onclick = function () { window.tooluseSeek(s.t0); };
      strip.appendChild(seg);
      const lab = document.createElement("div");
      lab.className = "tooluse-mark-label"; lab.textContent = s.short; lab.title = s.title; lab.dataset.t0 = s.t0;
      lab.style.cssText = "position:absolute;white-space:nowrap;cursor:pointer;pointer-events:auto;font:11px sans-serif;padding:0 2px;" +
        "background:rgba(255,255,255,0.85);border-left:2px solid " + s.colour + ";left:" + x0 + "px";
      lab.onclick = seg.onclick;
      strip.appendChild(lab);
      const w = lab.getBoundingClientRect().width;
      const row = ends.findIndex(function (e) { return e <= x0 - 2; });
      if (row < 0) { lab.remove(); return; }  // no room on any row: the stretch's tooltip keeps the label
      ends[row] = x0 + w; lab.style.bottom = (8 + 14 * row) + "px"; lab.dataset.row = row;
    });
    strip.style.height = (8 + 14 * rows) + "px";
    return true;
  }
  const wait = setInterval(function () { if (build()) clearInterval(wait); }, 200);
  window.addEventListener("resize", build);
})();
"""


def timeline_html(rec: Recording) -> str:
    """The marked timeline of ``rec``'s spans for a player page: a positioned ``<div>`` and its script
    (empty when the recording has no spans)."""
    from .viewer import SPAN_NAMES

    duration = rec.duration_s()
    if not rec.spans or duration <= 0:
        return ""
    others: dict[str, str] = {}
    spans = []
    for s in rec.spans:
        colour = COMPONENT_COLOURS.get(s.label) or others.setdefault(s.label, PALETTE[len(others) % len(PALETTE)])
        spans.append({"t0": round(s.t0, 4), "t1": round(s.t1, 4), "label": s.label, "colour": colour,
                      "short": SPAN_NAMES.get(s.label, s.label), "title": f"{s.label}: {s.t0:.2f}-{s.t1:.2f} s"})
    script = _SCRIPT % {"spans": json.dumps(spans).replace("</", "<\\/"), "duration": json.dumps(duration),
                        "rows": ROWS}
    return (f'<div id="tooluse-timeline" aria-label="{html.escape("components of " + (rec.title or rec.kind))}" '
            'style="position:fixed;z-index:1000;display:none;pointer-events:none"></div>'
            f"<script>{script}</script>")


__all__ = ["COMPONENT_COLOURS", "PALETTE", "ROWS", "timeline_html"]
