site_name: quadtune
site_description: Tune a structural-synthesis quadrotor trajectory controller and analyse its PX4 flights
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
  navigation_depth: 3
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition
# --strict turns every warning into a failure: a broken link or anchor fails the build.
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
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Commands:
      - Overview and exit codes: commands/index.md
      - simulate: commands/simulate.md
      - sweep: commands/sweep.md
      - design: commands/design.md
      - trim: commands/trim.md
      - analyze: commands/analyze.md
      - identify: commands/identify.md
      - upload: commands/upload.md
      - fly: commands/fly.md
      - sitl: commands/sitl.md
  - Concepts:
      - Frames and units: concepts/frames-and-units.md
      - Configuration: concepts/configuration.md
      - The controller: concepts/controller.md
      - The control law: control-law.md
      - The simulator: concepts/simulator.md
      - The stand-in: concepts/stand-in.md
      - PX4 facts: concepts/px4-facts.md
      - Reliability: concepts/reliability.md
  - Reference:
      - CLI reference: reference/cli.md
      - JSON schemas: reference/schemas.md
      - Modules: reference/modules.md
  - Benchmarks: benchmarks.md
  - Tests: testing.md
  - Architecture: architecture.md
