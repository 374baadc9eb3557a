#!/usr/bin/env bash
# Install granmix itself into the rules' conda environment. Snakemake runs this script
# from the directory the workflow runs in; GRANMIX_SOURCE may point to the repository
# when that is elsewhere.
set -euo pipefail
python -m pip install --no-deps --quiet "${GRANMIX_SOURCE:-.}"
