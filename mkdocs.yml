site_name: memmae
site_description: Fault detection and diagnosis of spacecraft reaction wheels (MEMMAE and EMMAE), Rust core, Python package
repo_url: ""
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default
nav:
  - Home: index.md
  - Quickstart: quickstart.md
  - The method: method.md
  - Your data:
      - Telemetry format: telemetry.md
      - Spacecraft configuration: configuration.md
      - Scenarios: scenarios.md
  - Tuning and campaigns: tuning.md
  - Flight software: embedded.md
  - Inside Basilisk: basilisk.md
  - Metrics: metrics.md
  - Output files:
      - telemetry.csv, truth.csv: outputs/simulate.md
      - events.csv: outputs/events.md
      - status.csv: outputs/status.md
      - diagnosis.json: outputs/diagnosis-json.md
      - report.png: outputs/report-png.md
      - campaign outputs: outputs/campaign.md
      - reproduce outputs: outputs/reproduce.md
  - Reference:
      - Command line: cli.md
      - Python API: api/python.md
      - Rust API: api/rust.md
  - Design notes: DESIGN.md
  - Benchmarks: benchmarks.md
  - Changelog: changelog.md
  - Citing: citing.md
exclude_docs: |
  hooks/
  run_notebook.py
  rust/**/*.md
hooks:
  - docs/hooks/generated.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
extra_javascript:
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [python]
          options:
            extensions:
              - docs/hooks/griffe_roles.py:ReSTRoles
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
