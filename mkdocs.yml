# The documentation site: `make docs` builds it into site/ (strict: any warning, such as a broken
# link, a missing page or an unresolved API reference, fails the build). It builds offline:
# MathJax is vendored under docs/javascripts/mathjax/ and the theme loads no web fonts.
site_name: hopperlab
site_description: Periodic gaits and stride-map stability of three-dimensional point-mass hoppers
repo_name: hopperlab
docs_dir: docs
site_dir: site
strict: true
# pages as page.html, so that the built site reads from a folder (file://) as well as a server
use_directory_urls: false

validation:
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

exclude_docs: |
  hooks/

hooks:
  - docs/hooks/cli_reference.py

theme:
  name: material
  font: false  # the system's fonts: nothing fetched from the web
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - toc.follow
    - toc.integrate  # the page's contents in the left sidebar: a wider column for code and output
  palette:
    - scheme: default
      primary: indigo
      accent: indigo
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      primary: indigo
      accent: indigo
      toggle:
        icon: material/brightness-4
        name: Light mode

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            show_root_heading: true
            show_symbol_type_heading: true
            heading_level: 2

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - footnotes
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight:
      anchor_linenums: false
  - pymdownx.inlinehilite
  # math: $...$ inline, $$...$$ displayed (or \(...\) and \[...\]), typeset by MathJax
  - pymdownx.arithmatex:
      generic: true

extra_javascript:
  - javascripts/mathjax-config.js
  # MathJax 3.2.2 (npm package mathjax, es5/tex-svg-full.js; Apache-2.0, LICENSE beside it)
  - javascripts/mathjax/tex-svg-full.js

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The hoppers: hoppers.md
  - Conventions and decisions: conventions.md
  - How the code is laid out: architecture.md
  - Tutorials:
      - A gait and its eigenvalues: tutorials/gait.md
      - A branch of gaits: tutorials/branch.md
      - A stability atlas: tutorials/atlas.md
      - Boundaries in two parameters: tutorials/boundary.md
      - Simulation and control: tutorials/simulate.md
      - Rough ground and steps: tutorials/robustness.md
      - A morphology of your own: tutorials/morphology.md
      - Design a stable runner: tutorials/design.md
  - Gallery: gallery.md
  - Command line: cli.md
  - API reference: api.md
  - Performance: performance.md
  - Validation: validation.md
