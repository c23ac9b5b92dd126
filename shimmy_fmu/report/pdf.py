"""Print a report page to PDF with the headless Chromium the tests already use (``--print-to-pdf``).

The page's own print style sheet does the layout (no sidebar, page numbers in the margin, formulas
scaled to the page width); Chromium's header and footer (date, file URL) are switched off.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

#: paper sizes the report prints on (CSS ``@page size`` keywords)
PAPERS = ("A4", "Letter")

#: the longest temporary folder Chromium starts in: its singleton socket is
#: ``$TMPDIR/org.chromium.Chromium.XXXXXX/SingletonSocket`` and a Unix socket's path holds at most 107 bytes
#: (beyond, Chromium aborts: "Socket path too long")
MAX_CHROMIUM_TMPDIR = 107 - len("/org.chromium.Chromium.XXXXXX/SingletonSocket")


def chromium() -> str | None:
    """The Chromium executable on PATH, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


def chromium_env() -> dict[str, str]:
    """The environment to start Chromium in: this one, with ``TMPDIR`` moved to ``/tmp`` (or ``/var/tmp``,
    ``/dev/shm``) when the temporary folder's path is longer than :data:`MAX_CHROMIUM_TMPDIR` bytes."""
    env = dict(os.environ)
    if len(os.fsencode(tempfile.gettempdir())) > MAX_CHROMIUM_TMPDIR:
        for d in ("/tmp", "/var/tmp", "/dev/shm"):
            if os.path.isdir(d) and os.access(d, os.W_OK | os.X_OK):
                env["TMPDIR"] = d
                break
    return env


class PdfUnavailable(RuntimeError):
    """No Chromium to print with (the message says how to install one)."""


def html_to_pdf(html: str, pdf: str | Path, *, timeout: float = 120.0) -> Path:
    """Print the HTML text to ``pdf`` with headless Chromium.

    Raises:
        PdfUnavailable: Chromium is not installed.
        RuntimeError: Chromium failed (its exit status and last line of output).
    """
    exe = chromium()
    if exe is None:
        raise PdfUnavailable("no PDF written: chromium is not installed (Debian: apt-get install -y chromium); "
                             "index.html prints to PDF from any browser")
    pdf = Path(pdf).resolve()
    with tempfile.TemporaryDirectory(prefix="shimmy-pdf-") as tmp:
        page = Path(tmp) / "print.html"
        page.write_text(html)
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", f"--user-data-dir={tmp}/profile",
               "--no-pdf-header-footer", "--virtual-time-budget=10000", f"--print-to-pdf={pdf}", page.as_uri()]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=chromium_env())
    if r.returncode != 0 or not pdf.exists() or pdf.stat().st_size == 0:
        lines = (r.stderr or r.stdout).strip().splitlines() or [""]
        why = next((ln for ln in lines if ":FATAL:" in ln), lines[-1])      # Chromium's own reason, if it gave one
        raise RuntimeError(f"chromium --print-to-pdf failed (exit {r.returncode}): {why}")
    return pdf
