"""Shared test set-up: headless matplotlib; small test models built with the declaration API."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
