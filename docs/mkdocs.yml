# The documentation site: `make docs` builds it into docs/site/ (open docs/site/index.html).
# MkDocs with Material and mkdocstrings: the project's pages are Markdown already and are included
# as they are; mkdocstrings reads the API's docstrings and type hints without importing it, and
# `--strict` turns a broken link or anchor, an unresolved cross-reference or a page missing from the
# navigation into a failed build (tests/docs/test_site.py).
site_name: DAC framework
site_description: Value decomposition and centralised critics for factorised action spaces
# The hook (docs/hooks.py) serves every page from its repository path, so a link works the same
# on disk and in the site; docs_dir holds the pages that live here.
docs_dir: reference
site_dir: site
use_directory_urls: false
strict: true
hooks:
  - hooks.py

nav:
  - Home: README.md
  - Guides:
      - Adding a piece: framework/EXTENDING.md
      - Coordination tasks: framework/envs/COORDINATION.md
      - Offline datasets: framework/datasets/README.md
      - Measurements: framework/bench/README.md
      - Ablation studies: ablations/README.md
      - Figures: paper_figures/README.md
      - Results: paper_figures/RESULTS.md
  - Reference:
      - Configuration: docs/reference/config.md
      - Python API: docs/reference/api.md
      - Interfaces: docs/reference/interfaces.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

theme:
  name: material
  font: false          # no web fonts: the system's, nothing fetched
  features:
    - navigation.sections
    - search.highlight

markdown_extensions:
  - tables
  - attr_list
  - md_in_html
  - toc:
      permalink: true
      # GitHub's heading anchors, so a page's #links work on disk and in the site alike
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - pymdownx.highlight
  - pymdownx.superfences

extra_css: [docs/assets/reference.css]
extra:
  # The offline plugin's file:// search needs this shim; the copy here keeps it from a CDN.
  polyfills: [docs/assets/iframe-worker-shim.js]
  generator: false

plugins:
  - search:
      # a key path's parts are words (actor.gumbel_q_scale finds gumbel_q_scale), a number's dot is not
      separator: '[\s\-,:!=\[\]()"/]+|\.(?!\d)'
  - offline            # the site and its search work from file:// with no server
  - mkdocstrings:
      handlers:
        python:
          paths: [..]
          options:
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            signature_crossrefs: true
            separate_signature: true
            docstring_style: google
            merge_init_into_class: true
            show_submodules: true
            members_order: __all__
            group_by_category: false
            preload_modules: [strategies]   # api.recovery lives in strategies.show
