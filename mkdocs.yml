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
    # the page's table of contents in the left navigation: the content column gets the width
    # of the right sidebar, and the eight-column leaderboards fit at 1280 px
    - toc.integrate
extra_css:
  - stylesheets/extra.css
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
            # the docstrings' Sphinx roles (:func:`x`) become cross-references
            extensions:
              - ortho_gym.site:SphinxRoles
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
  - Installation: install.md
  - Environments:
      - envs/index.md
      - PlanarCircle-v2: envs/PlanarCircle-v2.md
      - PolishPlane-v2: envs/PolishPlane-v2.md
      - PolishSphere-v2: envs/PolishSphere-v2.md
      - GrindCylinder-v2: envs/GrindCylinder-v2.md
      - PolishPanel-v2: envs/PolishPanel-v2.md
      - WriteBoard-v2: envs/WriteBoard-v2.md
      - Contact-v2: envs/Contact-v2.md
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
