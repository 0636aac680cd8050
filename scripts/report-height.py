#!/usr/bin/env python3
"""The height of a report page in headless chromium at 1400 px wide (docs/report.md, "Size").

usage: scripts/report-height.py DIR/report.html   -> prints "PAGE <scrollHeight px>"

A copy of the page with a script appended that writes
document.documentElement.scrollHeight into the DOM is dumped by
chromium --dump-dom (as tests/integration/report_browser_test.cc's probe
does); the copy and the browser profile are removed afterwards.
"""
import os
import shutil
import subprocess
import sys
import tempfile

PROBE = ('<script>document.body.insertAdjacentHTML("beforeend", "<pre>PAGE " + '
         'document.documentElement.scrollHeight + "</pre>")</script>')


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    page = sys.argv[1]
    html = open(page, encoding="utf-8").read()
    at = html.rfind("</body>")
    copy = page[:-len(".html")] + "_height_probe.html"
    profile = tempfile.mkdtemp()
    try:
        with open(copy, "w", encoding="utf-8") as f:
            f.write(html[:at] + PROBE + html[at:])
        out = subprocess.run(["timeout", "120", os.environ.get("HRSG_CHROMIUM", "chromium"), "--headless",
                              "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-extensions",
                              "--hide-scrollbars", "--user-data-dir=" + profile, "--window-size=1400,4000",
                              "--dump-dom", "file://" + os.path.abspath(copy)],
                             capture_output=True, text=True, check=False).stdout
    finally:
        shutil.rmtree(profile, ignore_errors=True)
        if os.path.exists(copy):
            os.remove(copy)
    at = out.rfind("PAGE ")
    if at < 0:
        sys.exit("report-height: chromium did not run the probe")
    print(out[at:out.find("<", at)])


if __name__ == "__main__":
    main()
