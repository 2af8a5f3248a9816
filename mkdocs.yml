site_name: rc_bullet
site_description: RecoveryChaining in PyBullet - learning recovery policies for model-based manipulation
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
  - Concepts: concepts.md
  - Tasks:
      - Pick-place: tasks/pick-place.md
      - Shelf: tasks/shelf.md
      - Cluttered shelf: tasks/cluttered-shelf.md
      - Stack: tasks/stack.md
  - Reproducing the paper: reproduce.md
  - Results: results.md
  - File formats: formats.md
  - Your own task: new_task.md
  - Your own robot: own-robot.md
  - Deploying a recovery: deploy.md
  - Tools and benchmarks: tools.md
  - Command line: cli.md
  - Architecture: architecture.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
