site_name: propsched
site_description: >-
  Design an aircraft propeller, find its blade resonances, and schedule its rpm and pitch over
  a mission at minimum energy, clear of the resonances.
repo_name: propsched
docs_dir: docs
site_dir: site
strict: true
# the hooks are build code, not pages
exclude_docs: |
  hooks/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    primary: indigo

hooks:
  - docs/hooks/cli_reference.py  # reference/cli.md written from propsched's argparse parser

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: null   # reST-flavoured prose docstrings, rendered as written
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      # pages that show a file of the repository (a mission README, the design README, the
      # changelog) include it from the checkout's root, so the text lives in one place
      base_path: ["."]
      check_paths: true

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - How-to:
      - Run propsched: guide/running.md
      - Schedule a mission: guide/scheduling.md
      - Batches, clusters and resumable studies: guide/batches.md
      - Python API: guide/python-api.md
      - Tests and CI: guide/testing.md
      - Operating envelope: guide/operating-envelope.md
      - Baselines: guide/baselines.md
      - Powertrain: guide/powertrain.md
      - Schedule results: guide/schedule-results.md
  - Reference:
      - Command line: reference/cli.md
      - File formats: reference/file-formats.md
      - Missions: reference/missions.md
      - Python API: reference/api.md
      - Code layout: reference/layout.md
      - Threat model and input limits: reference/threat-model.md
  - Theory:
      - BEM: theory/bem.md
      - Design: theory/design.md
      - Schedule: theory/schedule.md
      - Blade structure: theory/structure.md
      - Polars, Reynolds number, transition and Mach: theory/polars.md
  - Validation:
      - Against the paper: validation/paper.md
      - Against peer codes and analytical solutions: validation/peers.md
      - Against measured data: validation/measured.md
  - Benchmarks:
      - Figures: benchmarks.md
      - Start-up, analysis point, fleet: benchmarks/speed.md
      - Design evaluation and workers: benchmarks/design.md
  - Changelog: changelog.md
