site_name: ortho-gym
site_description: Gymnasium environments for contact-rich robot force control, with the orthogonalization-principle controllers as baselines
repo_name: ortho-gym
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          # the package laid out at its import names by `python -m ortho_gym.site`
          # (envs/ and baselines/ are installed as ortho_gym.envs / ortho_gym.baselines)
          paths: [build/docs_src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            show_if_no_docstring: false
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
nav:
  - Home: index.md
  - Environments:
      - envs/index.md
      - PlanarCircle-v1: envs/PlanarCircle-v1.md
      - PolishPlane-v1: envs/PolishPlane-v1.md
      - PolishSphere-v1: envs/PolishSphere-v1.md
      - GrindCylinder-v1: envs/GrindCylinder-v1.md
      - PolishPanel-v1: envs/PolishPanel-v1.md
      - WriteBoard-v1: envs/WriteBoard-v1.md
      - Contact-v1: envs/Contact-v1.md
  - Controllers:
      - controllers.md
      - Adaptive hybrid control: adaptive.md
      - Iterative learning control: ilc.md
      - Comparators: comparators.md
  - Evaluation: evaluate.md
  - Residual RL: residual_rl.md
  - Benchmark: benchmark.md
  - Validation: validation.md
  - The paper's laws: paper_laws.md
  - Notation: notation.md
  - Performance: performance.md
  - Simulator pitfalls: simulator_pitfalls.md
  - Development: development.md
  - API reference: api.md
