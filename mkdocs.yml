site_name: fosc-mj
site_description: Bin Yao's adaptive robust control of the floating oscillator, validated in MuJoCo
docs_dir: docs
site_dir: site
# page.html, not page/: the site opens from site/index.html on disk as well as served
use_directory_urls: false
repo_name: fosc-mj

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default

markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences

plugins:
  - search
  # executes docs/tutorial.ipynb at build time, so the page shows its figures; the notebook
  # writes its runs into a temporary folder (tests/test_tutorial.py)
  - mkdocs-jupyter:
      execute: true
      allow_errors: false
      include_source: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Commands and scenarios: usage.md
  - Glossary: glossary.md
  - Tutorial:
      - From install to your first recording: getting-started.md
      - The teaching demos and what they show: demos.md
      - The demos from Python (notebook): tutorial.ipynb
  - The model:
      - Plant: plant.md
      - Controllers: controllers.md
      - What the estimates mean: estimates.md
      - "DIARC: estimates that converge": diarc.md
      - Tuning: tuning.md
  - Results:
      - Results: results.md
      - "Benchmark: held-out cases": benchmark.md
      - Effects and stress: effects.md
      - Sensing and the testbed: sensing.md
      - Theorem checks: theorems.md
  - Using the runs:
      - Recording: recording.md
      - Environment: environment.md
      - Performance: performance.md
      - "Scale: beyond one machine": scale.md
      - "A twin of your rig: identify": identify.md
      - Security: security.md
  - Architecture:
      - Architecture: architecture.md
      - Generated parts of the compiled loop: architecture-generated.md
