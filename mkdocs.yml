# The docs site: `make docs` regenerates the pages written from the code and builds it into site/ (strict:
# a broken link or a page missing from the nav fails). Everything it serves is local: no web fonts, no CDN.
site_name: hopper-rrt
site_description: Feedback motion planning of a spring-mass hopper by composing orbital Lyapunov functions with RRT
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false

theme:
  name: material
  font: false          # Material's default loads Roboto from Google Fonts; the system's fonts instead
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            docstring_style: sphinx
            show_if_no_docstring: false

nav:
  - Home: index.md
  - Usage:
      - The hopper command: usage/cli.md
      - Errors: usage/errors.md
      - The REST API: usage/rest.md
      - The dashboard: usage/dashboard.md
  - Operations:
      - Deploying: operations/deploy.md
      - Settings: operations/settings.md
      - Security: operations/security.md
      - Faults: operations/faults.md
  - Design:
      - Architecture: design/architecture.md
      - The model: design/model.md
      - Robots: design/robots.md
      - The model on terrain: design/terrain.md
      - Control on terrain: design/terrain-control.md
      - The store: design/store.md
      - Testing: design/testing.md
      - "Tests against real parts": design/tests-real-parts.md
      - The parts' API: design/api.md
  - Results:
      - results/index.md
      - The model: results/model.md
      - The main job: results/optimise.md
      - The solver per initial condition: results/solver.md
      - Robots: results/robots.md
      - Coverage: results/coverage.md
      - The policy: results/policy.md
      - Planning: results/plan.md
      - Load: results/load.md
      - "The job's fixed cost": results/handoff.md
      - The pipeline: results/pipeline.md
      - Scale: results/scale.md
      - Soak: results/soak.md
      - Feedback execution: results/robustness.md
      - Feedback over verified funnels: results/robustness-funnels.md
      - The execute job fanned out: results/execution-job.md
      - Dashboard pages: results/dashboard.md
      - Online control: results/online.md
      - "Online control: clearance": results/online-clearance.md
      - "Online control: sigma": results/online-sigma.md
      - "Online control: model error": results/online-model-error.md
      - POST /control: results/control.md
      - Verified funnels: results/funnels.md
      - Optimal plans: results/optimal.md
      - Server resources: results/resources.md
      - Goal composition: results/goal-composition.md
      - Control on terrain: results/terrain.md
      - Security: results/security.md
  - Findings: findings.md

extra:
  generator: false     # no "Made with Material" footer link
