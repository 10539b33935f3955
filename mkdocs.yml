site_name: ttpjax
site_description: Differentiable NVESD Targeting Task Performance (TTP) model in JAX
docs_dir: docs
site_dir: site
strict: false
exclude_docs: |
  make_scenarios_md.py
  griffe_roles.py

theme:
  name: material
  font: false          # no web fonts: the site builds and reads offline
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Home: index.md
  - The model: model.md
  - Scenario files: scenarios.md
  - Architecture: architecture.md
  - API reference:
      - Overview: api/index.md
      - Performance: api/performance.md
      - Design and search: api/design.md
      - Sweeps: api/sweep.md
      - Uncertainty bands: api/uncertainty.md
      - Scenarios: api/scenarios.md
      - Imagers: api/imagers.md
      - Physics: api/physics.md
      - Numerics: api/numerics.md
      - Output and CLI: api/output.md
      - Reference path: api/reference.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_roles.py:SphinxRoles
            docstring_style: google
            docstring_options:
              warn_missing_types: false  # units and shapes are in the text
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_if_no_docstring: true
            members_order: source
            filters: ["!^_"]
            heading_level: 3
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: false
