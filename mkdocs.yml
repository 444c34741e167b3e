# The documentation site: `pip install ".[docs]" && mkdocs build --strict` (CI runs it).
# The guides are the Markdown files of docs/; the API reference is generated from the
# docstrings by mkdocstrings (docs/reference/).
site_name: eospp
site_description: Evolutionary online swarm path planning for UAV formation transition
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Guides:
      - The model: model.md
      - Reproducing the paper: reproduction.md
      - Comparison with peers: comparison.md
      - Three dimensions: three-dimensions.md
      - Dynamics and shows: dynamics.md
      - Drone shows, step by step: shows.md
      - Environments (RL): environments.md
      - Decentralised flight: decentralised.md
      - Safety and robustness: robustness.md
      - Performance: performance.md
  - Design:
      - Architecture: architecture.md
      - Decisions: decisions.md
  - API reference:
      - eospp.plan: reference/api.md
      - Observations and plans: reference/observation.md
      - Scenarios: reference/scenario.md
      - Planners: reference/planners.md
      - World and runs: reference/world.md
      - Results and exports: reference/results.md
      - Experiments: reference/experiments.md
      - Environments: reference/env.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            docstring_section_style: list
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
validation:
  omitted_files: info
  absolute_links: info
  unrecognized_links: warn
  anchors: warn
