# Conda environment for running the workflow with `snakemake --use-conda` or by hand.
# The pip section installs the same pinned versions as `make setup`.
name: pfavatar
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - torch==2.13.0
      - -r requirements.txt
# then, for MediaPipe without its clashing pins:  pip install --no-deps -r envs/requirements-nodeps.txt
