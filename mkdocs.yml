site_name: nes-env
site_description: Learned flutter control with a nonlinear energy sink
docs_dir: docs
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments:
      - Overview: envs/index.md
      - AirfoilNES: envs/airfoil-nes.md
      - AirfoilNESDesign: envs/airfoil-nes-design.md
      - Vector env: envs/vector.md
      - Every keyword: envs/keywords.md
  - The device: device.md
  - Evaluation and baselines: evaluation.md
  - Device limits: yardsticks.md
  - Training: training.md
  - Results: results.md
  - Nonlinear analysis: analysis.md
  - Recording: recording.md
  - The model: model.md
  - Numerics: numerics.md
  - Glossary: glossary.md
  - Known limits: limits.md
  - Benchmarks: benchmarks.md
  - Development: development.md
  - Changelog: changelog.md
  - API:
      - params: api/params.md
      - dynamics: api/dynamics.md
      - integrate: api/integrate.md
      - gusts: api/gusts.md
      - analysis: api/analysis.md
      - tasks: api/tasks.md
      - envs: api/envs.md
      - recording: api/recording.md
      - sb3: api/sb3.md
      - evaluation: api/evaluation.md
      - baselines: api/baselines.md
      - training: api/training.md
      - cli: api/cli.md
