site_name: contour-gym
site_description: Gymnasium environments and a numba simulation of the Ghaffari-Ulsoy two-axis contouring stage
repo_url: https://github.com/contour-gym/contour-gym
edit_uri: ""
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy

markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences

# a broken link, a broken anchor or a page missing from the nav fails `mkdocs build --strict`
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

# docs/results/data is a link to benchmarks/results (the result files the pages cite); only its
# figures and tables are part of the site
exclude_docs: |
  results/data/**/runs/
  results/data/probes/
  results/data/**/*.json
  results/data/*.txt

not_in_nav: |
  results/data/**

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments: environments.md
  - Toolpaths: toolpaths.md
  - The model: model.md
  - The bench: bench.md
  - The kernel: kernel.md
  - Reproduction: reproduction.md
  - Training: training.md
  - Evaluation protocol: evaluation.md
  - "Protocol: scenario families": protocol.md
  - Results:
      - results/index.md
      - "Round 1: agents against tuned gains": results/01-first-protocol-round.md
      - "Round 2: headroom": results/02-headroom.md
      - "Round 3: preset gains": results/03-preset-gains.md
      - "Round 4: program preview": results/04-program-preview.md
      - "Round 5: validation centre": results/05-validation-centre.md
      - "Round 6: the gain line": results/06-gain-line.md
      - "Round 7: preset2_ppo": results/07-preset2-ppo.md
      - "Round 8: a bench that does not sing": results/08-quiet-bench.md
      - "Round 9: scenario families and their headroom": results/09-families-headroom.md
      - "Round 10: agents with memory on machining": results/10-agents-that-move.md
      - "Leaderboard (generated)": results/leaderboard.md
  - Speed: speed.md
  - Architecture: architecture.md
