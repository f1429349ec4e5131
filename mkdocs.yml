site_name: masp
site_description: A PettingZoo shuttle-routing environment, planners, OR-Tools DARP baselines, GAIL->PPO and MAPPO trainers, one evaluator
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The environment: env.md
  - Road networks: networks.md
  - Demand from trips: demand.md
  - Episodes on the map: maps.md
  - City scale: city.md
  - The array fleet core: fleet-core.md
  - Benchmark tasks: tasks.md
  - Baselines: baselines.md
  - Training: training.md
  - Sweeps: sweeps.md
  - RLlib: rllib.md
  - Evaluation: evaluation.md
  - Architecture: architecture.md
  - API reference: api.md
  - The published env: published-env.md
  - Experiments: experiments.md
  - Mutation testing: mutation.md

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
      # GitHub's anchors ("The N = 4 env" -> "#the-n--4-env"), which docs/experiments.md and the README link to
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_if_no_docstring: true
            show_root_heading: true
            show_submodules: false
            members_order: source
            heading_level: 2

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
