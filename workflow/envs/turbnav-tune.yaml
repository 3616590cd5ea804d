# Software environment of the tuning study's rules (workflow/rules/tuning.smk; used with
# `snakemake --sdm conda`): turbnav with its [tune] extra (Optuna, and scikit-learn for the
# fANOVA importances).
channels:
  - conda-forge
dependencies:
  - python>=3.10
  - numpy>=1.26
  - scipy>=1.11
  - numba>=0.59
  - xarray>=2024.6
  - zarr>=3.0
  - pandas>=2.1
  - matplotlib>=3.8
  - jsonschema>=4.0
  - pyyaml>=6.0
  - pip
  - pip:
      - -e ../..[tune]
