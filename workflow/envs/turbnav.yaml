# Software environment of every rule (used with `snakemake --sdm conda`). The default run
# uses the current Python environment, where `pip install -e .` has installed turbnav.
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
      - -e ../..
