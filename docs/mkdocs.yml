# The documentation site: the hand-written pages of this folder and the API
# reference generated from the package's docstrings and its core's type stubs
# (envs/fvvha_gym/_core.pyi). `make docs` builds it into target/site with
# warnings as errors; `make docs-serve` serves it while editing.
site_name: fvvha-gym
site_description: Gymnasium environments of a camless engine valve's hydraulic actuator, simulated at 50 kHz in Rust
docs_dir: .
site_dir: ../target/site
# The pages stay plain Markdown that reads on any git host; the site is built
# from the same files (the same-dir plugin lets this file live beside them).
exclude_docs: |
  griffe_conventions.py
  site_hooks.py
hooks: [site_hooks.py]
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Home: index.md
  - Environments: environments.md
  - Agents: agents.md
  - Agents on -v2: agents-results.md
  - The -v1 agents: agents-results-v1.md
  - Controllers: controllers.md
  - Physics: physics.md
  - Performance: performance.md
  - Parameters: parameters.md
  - Glossary: glossary.md
  - Native policies: native-policies.md
  - API reference:
      - reference/index.md
      - Environments: reference/environments.md
      - Simulation and parameters: reference/simulation.md
      - Reference scores: reference/scores.md
      - Policies and agents: reference/policies.md
      - Stable-Baselines3 adapter: reference/sb3.md
      - Errors: reference/errors.md
markdown_extensions:
  - tables
  - admonition
  # Anchors as git hosts make them (a heading's "-v3" keeps its hyphen), so the
  # pages' links work on both.
  - toc:
      permalink: true
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - pymdownx.superfences
  - pymdownx.highlight
validation:
  nav: {omitted_files: warn, not_found: warn}
  links: {not_found: warn, anchors: warn, absolute_links: info, unrecognized_links: warn}
plugins:
  - same-dir
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [../envs]
          options:
            extensions: [griffe_conventions.py]
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2
