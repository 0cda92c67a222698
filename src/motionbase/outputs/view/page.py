"""The view's page: the figure as one self-contained HTML file, plotly.js embedded, opening at ``#t=SECONDS``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import plotly.graph_objects as go


from motionbase.outputs.view.reader import ViewError

# -- the page ----------------------------------------------------------------------------------

# reports uncaught errors and console.error in a form a headless browser's log shows plainly
_ERROR_TRAP = """<script>
window.addEventListener('error', function (e) { console.log('MBVIEW-ERROR ' + e.message); });
window.addEventListener('unhandledrejection', function (e) {
  console.log('MBVIEW-ERROR ' + ((e.reason && e.reason.message) || e.reason));
});
(function () {
  var error = console.error;
  console.error = function () {
    console.log('MBVIEW-ERROR ' + Array.prototype.join.call(arguments, ' '));
    error.apply(console, arguments);
  };
})();
</script>"""

# after the plot and its frames: go to the frame nearest #t=SECONDS, then report the frame shown
_SEEK = """
var gd = document.getElementById('{plot_id}');
var times = gd.layout.meta.frame_times;
function shown(k) {
  // two animation frames: the 3D scene has drawn the frame before anyone looks
  requestAnimationFrame(function () { requestAnimationFrame(function () {
    gd.setAttribute('data-frame', String(k));
    console.log('MBVIEW-READY frame ' + k + ' t=' + times[k]);
  }); });
}
function seek() {
  var match = /[#&]t=([-+0-9.eE]+)/.exec(window.location.hash);
  if (!match) { shown(0); return; }
  var want = parseFloat(match[1]), k = 0;
  for (var i = 1; i < times.length; i++) if (Math.abs(times[i] - want) < Math.abs(times[k] - want)) k = i;
  Plotly.animate(gd, [String(k)], {mode: 'immediate', frame: {duration: 0, redraw: true},
                                   transition: {duration: 0}}).then(function () { shown(k); });
}
window.addEventListener('hashchange', seek);
seek();
"""


def write_html(fig: go.Figure, path: str | Path) -> Path:
    """Write the figure as one self-contained page (plotly.js embedded), atomically.

    The page opens at time 0, or at the frame nearest ``#t=SECONDS`` in its address.
    """
    path = Path(path)
    html = fig.to_html(
        include_plotlyjs=True,
        full_html=True,
        auto_play=False,
        post_script=_SEEK,
        default_width="100%",
        default_height="100vh",
        config={"responsive": True, "displaylogo": False},
    )
    html = html.replace("<head>", "<head>\n<meta charset='utf-8'>\n<title>motionbase view</title>\n" + _ERROR_TRAP, 1)
    html = html.replace("<body>", "<body style='margin: 0'>", 1)
    partial = path.with_name(f".{path.name}.partial")
    try:
        partial.write_text(html, encoding="utf-8")
        os.replace(partial, path)
    except OSError as error:
        raise ViewError(f"{path}: cannot write: {error.strerror}") from None
    return path
