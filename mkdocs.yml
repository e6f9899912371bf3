site_name: nbvtai
site_description: Next-best-view active 3D reconstruction (GenNBV) on Taichi, on CPU or GPU
docs_dir: docs
exclude_docs: |
  *.py
# Every warning fails the build: a broken link, a missing anchor, a docstring griffe cannot read.
strict: true

validation:
  nav:
    omitted_files: info  # study pages are reached from studies/index.md, not each from the nav
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

theme:
  name: material
  font: false  # no Google fonts: the site builds and reads offline
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # Read statically by griffe: nothing is imported, so neither Taichi nor torch is needed.
          paths: [.]
          options:
            extensions:  # grouped arguments (`width, height: ...`) and Sphinx roles, as the docstrings write them
              - docs/api/docstring_dialect.py:DocstringDialect
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: true
            members_order: source
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: true

nav:
  - Home: index.md
  - User guide:
      - Install: guide/install.md
      - Datasets: guide/datasets.md
      - Training: guide/training.md
      - Evaluation: guide/evaluation.md
      - The 3-D viewer: guide/viewer.md
      - Experiments: guide/experiments.md
      - Scaling out on Ray: guide/scale-out.md
      - The library: guide/library.md
      - Actions and collisions: guide/actions.md
  - Design: design.md
  - The paper's settings: paper.md
  - Studies: studies/index.md
  - API reference:
      - nbvtai.sim: api/sim.md
      - nbvtai.geometry: api/geometry.md
      - nbvtai.envs: api/envs.md
      - nbvtai.policies: api/policies.md
      - nbvtai.data: api/data.md
      - nbvtai.workflows: api/workflows.md
      - nbvtai.reporting: api/reporting.md
      - nbvtai.config: api/config.md
