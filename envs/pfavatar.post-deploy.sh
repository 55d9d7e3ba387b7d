#!/usr/bin/env bash
# Runs inside the freshly created conda env (Snakemake post-deploy hook): MediaPipe without its
# clashing pins, as `make setup` does (see requirements-nodeps.txt).
set -euo pipefail
pip install --no-deps mediapipe==0.10.21
