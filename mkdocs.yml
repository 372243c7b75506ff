site_name: jvtrack
site_description: Visual object tracking and stereo 3D tracking in pure, jit-compiled JAX
docs_dir: docs
site_dir: build/site
strict: true
exclude_docs: |
  /hooks/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy

hooks:
  - docs/hooks/site.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # the installed layout, laid out by docs/hooks/site.py (kernels/ as jvtrack/kernels ...)
          paths: [build/docs-api-tree]
          options:
            # the docstrings are Google style (Args:/Returns:); any other section title stays text
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_root_toc_entry: false
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 1
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

nav:
  - Home: index.md
  - Guide:
      - Tracking from Python: tracking.md
      - Command line: cli.md
      - Benchmark datasets: datasets.md
      - Benchmark toolkits: toolkits.md
      - Calibration and bundle adjustment: calibration.md
      - The concept tracker: concept-tracker.md
      - Robustness protocols: robustness.md
      - Stereo tracking and the AR viewer: stereo.md
      - "OpenIGTLink: the scalpel in 3D Slicer": openigtlink.md
      - Design notes: design.md
      - Layout: layout.md
  - Dissertation map: dissertation-map.md
  - Results: results.md
  - Decision records: decisions/index.md
  - API reference: reference/index.md
