"""The nightly batch: a folder (or manifest) of scans, each part planned by the one job
in its own process, skipped when nothing changed, summarised in summary.json / .html."""
