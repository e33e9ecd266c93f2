# The documentation site: `make docs` (mkdocs build --strict: any warning fails the build).
site_name: railmr
site_description: A railway vehicle with semiactive MR dampers (Liao & Wang 2003), on an analytic and a MuJoCo engine
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  _gen/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    scheme: default

# cli.md and parameters.md are generated at build time from the parser and the parameter schema.
hooks:
  - docs/_gen/reference.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: false
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.details

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Your first study: tutorial.md
  - User guide:
      - Commands and options: guide.md
      - Defaults and track levels: defaults.md
      - Vehicles: vehicles.md
      - Bring your own damper: damper_fit.md
      - The damper semiactive control needs: damper_map.md
      - Ride comfort: comfort.md
      - Results in pandas and MATLAB: results.md
      - Running on a cluster: cluster.md
      - Controllers: controllers.md
      - Extending railmr: extending.md
  - Reference:
      - CLI: cli.md
      - Parameters: parameters.md
      - Python API:
          - Overview: api/index.md
          - railmr_mj: api/railmr_mj.md
          - sim.runspec: api/runspec.md
          - sim.scenario: api/scenario.md
          - analysis.metrics: api/metrics.md
          - analysis.comfort: api/comfort.md
          - model.params: api/params.md
          - model.track: api/track.md
          - model.mr_damper: api/mr_damper.md
          - controllers.registry: api/registry.md
  - The model:
      - Model: model.md
      - Lateral dynamics and stability: lateral.md
      - Conventions and the MuJoCo model: conventions.md
      - Architecture: architecture.md
  - Results:
      - Reproduction: reproduction.md
      - Benchmarks: benchmarks.md
      - Performance: performance.md
      - Reliability: reliability.md
  - Changelog: changelog.md
