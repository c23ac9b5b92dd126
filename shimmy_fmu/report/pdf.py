"""Print a report page to PDF with the headless Chromium the tests already use (``--print-to-pdf``).

The page's own print style sheet does the layout (no sidebar, page numbers in the margin, formulas
scaled to the page width); Chromium's header and footer (date, file URL) are switched off.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

#: paper sizes the report prints on (CSS ``@page size`` keywords)
PAPERS = ("A4", "Letter")


def chromium() -> str | None:
    """The Chromium executable on PATH, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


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
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0 or not pdf.exists() or pdf.stat().st_size == 0:
        last = (r.stderr or r.stdout).strip().splitlines()[-1:] or [""]
        raise RuntimeError(f"chromium --print-to-pdf failed (exit {r.returncode}): {last[0]}")
    return pdf
