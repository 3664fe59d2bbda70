site_name: halo-vrp
site_description: Min-max multi-robot routing with the HALO allocator, offline and online
repo_name: halo-vrp
docs_dir: docs
exclude_docs: |
  *.py
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorial: tutorial.md
  - File formats: formats.md
  - Offline methods: offline.md
  - The network and its training: model.md
  - The online setting: online.md
  - Benchmarks: benchmarks.md
  - Running on robots: onboard.md
  - Running on a cluster: cluster.md
  - Design decisions: design.md
  - API reference: api.md
  - Changelog: changelog.md

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences

extra_css:
  - stylesheets/extra.css

hooks:
  - docs/hooks.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            docstring_options:
              ignore_init_summary: true
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            heading_level: 2
