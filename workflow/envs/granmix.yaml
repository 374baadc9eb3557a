# Software of every rule, for `snakemake --sdm conda` (the default is to use the granmix
# installed where snakemake runs, e.g. the .venv of `make setup`). The rules call the
# granmix command line; granmix itself is installed into the environment from the
# repository by granmix.post-deploy.sh. LIGGGHTS is not on conda-forge: it comes from
# the system (Debian package liggghts, installed by `make setup`) and must be on PATH.
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - pip
  - numpy>=1.26
  - pandas>=2.1
  - scipy>=1.11
  - jinja2>=3.1
  - jsonschema>=4.19
  - pyyaml>=6.0
  - tqdm>=4.66
  - matplotlib-base>=3.8
  - pyvista>=0.43
  - openmpi
