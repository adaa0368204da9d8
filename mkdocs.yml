# The docs site: `mkdocs build --strict` (pip install -e ".[docs]"); tests/test_docs_build.py
# builds it in CI. Markdown pages as they are, and the API reference from the docstrings.
site_name: metairl-jax
docs_dir: docs
site_dir: site
strict: true
# Links out of docs/ (to the code, benchmarks/) are for reading on GitHub; every relative link
# resolves, which tests/test_docs.py::test_relative_links_resolve checks.
validation:
  links:
    not_found: info
theme:
  name: material
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - API reference: api.md
  - Algorithms:
      - AIRL: algorithms/airl.md
      - Meta-AIRL: algorithms/meta_airl.md
      - PolicyMetaAIRL: algorithms/policy_meta_airl.md
      - Meta-RNN: algorithms/meta_rnn.md
      - Meta-RNN-reward: algorithms/meta_rnn_reward.md
      - Meta-Attention: algorithms/meta_attention.md
      - PEMIRL: algorithms/pemirl.md
  - Add an algorithm: add-an-algorithm.md
  - Add an env: add-an-env.md
  - Your own Brax env: your-own-env.md
  - Several GPUs: multi-gpu.md
  - Design: design.md
  - Testing: testing.md
  - Protocol: protocol.md
  - EPIC: epic.md
  - Reports:
      - Fidelity: reports/fidelity.md
      - PointMass results: reports/results-point-mass.md
      - MuJoCo results: reports/results-mujoco.md
      - Beyond the paper: reports/beyond-the-paper.md
      - Benchmarks: reports/benchmarks.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          # the checkout's envs/ is installed as metairl_jax.envs; read statically, it is envs
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            separate_signature: true
            show_signature_annotations: false
            heading_level: 3
            docstring_style: google
            members_order: source
markdown_extensions:
  - tables
  - toc:
      permalink: true
