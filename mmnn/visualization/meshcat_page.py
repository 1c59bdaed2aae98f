"""The self-contained page: meshcat's static HTML, made seekable and labelled.

meshcat's ``static_html()`` replays the scene through ``fetch("data:...")``
promises; here they become synchronous calls in the original order, so the
scene is complete when the page's own script runs. That script copies the
twin's meshes from the robot's (they are embedded once), adds ``?t=`` and
``?hide=`` and the ``window.mmnn`` API, and a legend that states k.
"""

from __future__ import annotations

import html
import json
import re

from ..errors import MmnnError
from .plots import case_color, case_label


class RecordingError(MmnnError):
    """The meshcat scene could not be turned into a self-contained page."""


_COMMAND = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)\s*'
    r"\.then\(res => res\.arrayBuffer\(\)\)\s*"
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)

# Commands run synchronously and in order (meshcat's fetch() chains are
# asynchronous), so the scene is complete when the page script below runs.
_HEAD_SCRIPT = """<script>
function mmnn_command(b64) {
  const s = atob(b64);
  const a = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) a[i] = s.charCodeAt(i);
  viewer.handle_command_bytearray(a);
}
</script>"""

_PAGE_SCRIPT = """<script>
(function () {
  const config = __MMNN_CONFIG__;
  const animator = viewer.animator;
  const last = () => Math.max(0, animator.duration - 1e-6);
  const find = (path) => viewer.scene_tree.find(path.split("/").filter(Boolean));
  const api = {
    config: config,
    ready: false,
    duration: animator.duration,
    seek(t) {
      animator.pause();
      const s = Math.max(0, Math.min(Number(t) || 0, last()));
      animator.seek(s);
      animator.display_progress(s);
      return s;
    },
    play() { animator.play(); },
    pause() { animator.pause(); },
    setVisible(path, visible) {
      find("meshcat/" + path).object.visible = Boolean(visible);
      viewer.set_dirty();
    },
    time() { return animator.time; },
  };
  window.mmnn = api;
  for (const c of config.clones) {
    const source = find(c.from + "/<object>").object;
    const material = new MeshCat.THREE.MeshPhongMaterial(
      {color: c.color, opacity: c.opacity, transparent: true});
    viewer.set_object(c.to.split("/").filter(Boolean),
      new MeshCat.THREE.Mesh(source.geometry, material));
  }
  const params = new URLSearchParams(window.location.search);
  for (const p of (params.get("hide") || "").split(",")) {
    if (p) api.setVisible(p, false);
  }
  if (params.has("t")) api.seek(parseFloat(params.get("t")));
  const clock = document.getElementById("mmnn-time");
  (function tick() {
    clock.textContent = animator.time.toFixed(2);
    requestAnimationFrame(tick);
  })();
  // two frames later the seeked scene has been drawn and composited
  requestAnimationFrame(() => requestAnimationFrame(() => {
    api.ready = true;
    document.documentElement.setAttribute("data-mmnn-ready", "1");
  }));
})();
</script>"""

_STYLE = """<style>
body { overflow: hidden; }
#mmnn-legend { position: fixed; left: 8px; top: 8px; padding: 5px 9px;
  background: rgba(255, 255, 255, 0.85); color: #111; white-space: nowrap;
  font: 12px/1.45 sans-serif; border-radius: 4px; pointer-events: none; }
#mmnn-legend b { font-weight: 600; }
#mmnn-legend .dot { display: inline-block; width: 0.8em; height: 0.8em;
  border-radius: 50%; vertical-align: -0.05em; margin-right: 0.3em; }
</style>"""


def legend_html(scenario, runs, layout, trail, twin_layout) -> str:
    """The legend box: cases, colours, k and the scale ring, trail length."""
    k, ring = layout["magnify"], layout["ring_error"]

    def dot(label):
        color = case_color(label)
        return f'<span class="dot" style="background:{color}"></span>'

    lines = [
        f"<b>{html.escape(scenario)}</b> &nbsp; t = <span id='mmnn-time'>0.00</span> s",
        f"{dot(runs[0].label)}robot: <b>{html.escape(case_label(runs[0].label))}</b>",
    ]
    if len(runs) > 1:
        where = (
            f"shifted {layout['offset'][1]:.2f} m along +y"
            if twin_layout == "side"
            else "drawn over it"
        )
        what = " (no decoupler)" if runs[1].label == "none" else ""
        lines.append(
            f"{dot('none')}red twin: <b>{html.escape(case_label(runs[1].label))}</b>"
            f"{what}, {where}"
        )
    lines += [
        "white sphere: reference point; dark line: end-point trail",
        f"coloured marker: reference + <b>k = {k:g}</b> &times; (end-point "
        f"&minus; reference); ring: {ring * 1e6:g} &micro;m error (&times; k)",
    ]
    if trail is None:
        lines.append("trails: the whole run")
    elif trail > 0:
        lines.append(f"trails: the last {trail:g} s")
    return '<div id="mmnn-legend">' + "<br>".join(lines) + "</div>"


def finish_html(raw: str, title: str, legend: str, config: dict) -> str:
    """Meshcat's static page with in-order commands, the legend and the API."""
    found = len(re.findall(r"fetch\(\"data:", raw))
    page, replaced = _COMMAND.subn(r'mmnn_command("\1");', raw)
    if found == 0 or replaced != found or "<title>MeshCat</title>" not in page:
        raise RecordingError(
            f"meshcat's static HTML is not in the form this recorder expects "
            f"({replaced} of {found} scene commands recognised); is meshcat "
            f"still 0.3.x?"
        )
    page = page.replace(
        "<title>MeshCat</title>",
        f"<title>{html.escape(title)}</title>\n{_HEAD_SCRIPT}",
        1,
    )
    data = json.dumps(config).replace("</", "<\\/")  # safe inside <script>
    script = _PAGE_SCRIPT.replace("__MMNN_CONFIG__", data)
    extra = legend + _STYLE + script
    if "</body>" not in page:
        raise RecordingError("meshcat's static HTML has no </body>")
    return page.replace("</body>", extra + "\n</body>", 1)
