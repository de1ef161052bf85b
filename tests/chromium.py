"""Open an HTML page in headless Chromium and report whether each image decoded."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

requires_chromium = pytest.mark.skipif(
    shutil.which("chromium") is None, reason="chromium is not installed"
)

_CHECK_SCRIPT = """
<script>
window.addEventListener('load', function () {
  var out = [];
  document.querySelectorAll('img').forEach(function (img) {
    out.push(img.getAttribute('src') + '=' + (img.complete && img.naturalWidth > 0 ? 'ok' : 'bad'));
  });
  var p = document.createElement('pre');
  p.id = 'image-check';
  p.textContent = out.join(';');
  document.body.appendChild(p);
});
</script>
"""


def image_states(index: Path, profile_dir: Path) -> dict[str, str]:
    """``{img src: "ok" | "bad"}`` for every image of ``index`` as Chromium loads it.

    A copy of the page with a script that records whether each image decoded
    is written next to it (so relative links resolve) and removed afterwards.
    """
    probe = index.parent / "_probe.html"
    probe.write_text(
        index.read_text(encoding="utf-8").replace("</body>", _CHECK_SCRIPT + "</body>"),
        encoding="utf-8",
    )
    try:
        result = subprocess.run(
            [
                shutil.which("chromium"),
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={profile_dir}",
                "--virtual-time-budget=5000",
                "--dump-dom",
                probe.as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        probe.unlink()
    assert result.returncode == 0, result.stderr[-2000:]
    match = re.search(r'<pre id="image-check">([^<]*)</pre>', result.stdout)
    assert match, result.stdout[-2000:]
    return dict(item.split("=") for item in match.group(1).split(";") if item)
