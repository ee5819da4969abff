"""The report's command line, `python3 -m runs.report` (runs/report/page.py)."""

from runs.report.page import main

if __name__ == "__main__":
    raise SystemExit(main())
