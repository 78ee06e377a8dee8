site_name: fuzzyquad
site_description: Fuzzy-backstepping control of a planar quadruped robot
strict: true
docs_dir: docs

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

# the generator scripts and their raw data live beside the pages they write; they are not pages
exclude_docs: |
  *.py
  performance.json

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            # the docstrings' Sphinx roles (:func:`name`) as links to the reference
            extensions: [docs/griffe_roles.py:SphinxRoles]
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]

nav:
  - Home: index.md
  - Install: install.md
  - Tutorial: tutorial.md
  - User guide: guide.md
  - Command line: cli.md
  - Studies:
      - The paper's scenarios: scenarios.md
      - Stability and margins: stability.md
      - Sensing and estimation: sensing.md
      - Sensitivity of the verdicts: sensitivity.md
      - Motors and the 48 V rating: motors.md
      - Performance: performance.md
  - Paper map: paper-map.md
  - Design: design.md
  - API reference:
      - Overview: api/index.md
      - Parameters and configuration: api/parameters.md
      - Robot model: api/model.md
      - Gait and control: api/control.md
      - Simulation and results: api/simulation.md
      - Stability: api/stability.md
      - Sweeps: api/sweep.md
      - Figures and report: api/report.md
      - Errors: api/errors.md
  # notes for whoever works on the code; no user page links to them
  - Development:
      - dev/contributing.md
      - Performance history: dev/performance-history.md
      - Profile notes: dev/profile-notes.md
