# conda users: `conda env create -f environment.yml && conda activate vlmplan`
# Mirrors pyproject.toml; pip installs the project itself with every extra, held to the exact
# versions of the lock (requirements.lock, the versions `make test` passed with) as constraints.
name: vlmplan
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - numpy>=1.26
  - scipy>=1.11
  - trimesh>=4.0
  - rtree>=1.0
  - matplotlib>=3.8
  - tqdm>=4.60
  - pillow>=10
  - pyyaml>=6
  - pip:
      - -c requirements.lock    # the lock: pip's packages at the versions that passed
      - embreex>=2.17
      - highspy>=1.7
      - jax>=0.4.30
      - jaxlib>=0.4.30
      - opencv-python-headless>=4.8
      - meshcat>=0.3.2
      - torch==2.13.0          # CPU build; an unpinned torch pulls a multi-GB CUDA build
      - -e .[all]
