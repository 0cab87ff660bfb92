# The documentation site: python -m pip install -e '.[docs]' && python -m mkdocs build --strict
# (.ci/run builds it so; a broken link, a missing page or an API name that does not resolve fails).
site_name: pixel-terrain
site_description: Fully destructible pixel terrain as an ECS on esper, numpy and pygame-ce
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest

validation:
  nav:
    omitted_files: info
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

# The docs folder also holds the picture-making script, the API hook and the alias package
# of the extending guide's old import path: not pages.
exclude_docs: |
  *.py
  hooks/

hooks:
  - docs/hooks/package_tree.py

markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [build/api-source]   # written by docs/hooks/package_tree.py
          options:
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            inherited_members: true
            filters: ["!^_"]
            show_if_no_docstring: true
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Playing the demo: playing.md
  - "Tutorial: a game of one's own": tutorial.md
  - Examples gallery: gallery.md
  - Extending: extending.md
  - Scenes: scenes.md
  - Guides:
      - Systems and the schedule: schedule.md
      - The game layer: game-layer.md
      - Saves, replays and bad input: saves.md
  - The rules:
      - rules/index.md
      - The rules, exactly: rules/physics.md
      - Scalar twins and kernel paths: rules/kernels.md
      - Craters and ejecta: rules/craters.md
      - Granular flow: rules/granular-flow.md
      - Players, knockback and health: rules/players.md
      - Hard cases: rules/hard-cases.md
  - Architecture: architecture.md
  - Performance:
      - Performance and tradeoffs: performance.md
      - Tradeoffs report (generated): tradeoffs.md
  - API reference:
      - api/index.md
      - Sandbox: api/sandbox.md
      - Terrain, pixels and materials: api/world.md
      - Schedule and systems: api/schedule.md
      - Plugins and resources: api/plugins.md
      - Events: api/events.md
      - Components: api/components.md
      - Game layer and projectiles: api/game.md
      - The render loop: api/render.md
      - Scenes and emitters: api/scenes.md
      - Weapons and materials: api/plugins-shipped.md
      - Saves, replays and images: api/io.md
  - Changelog: changelog.md
