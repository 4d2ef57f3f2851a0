# make docs: the guides in docs/ and an API reference generated from the docstrings.
site_name: dexskill
site_description: Dexterous multi-fingered manipulation, from grasp mechanics to skills.
docs_dir: docs
site_dir: out/docs-site
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
# arithmatex leaves \( \) and \[ \] in the HTML; MathJax typesets them when the page is viewed.
extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions: [tools/griffe_math.py:MathBlocks]  # the docstrings' reST math as arithmatex
            docstring_style: google
            show_source: false
            show_root_heading: false
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
nav:
  - Home: index.md
  - Guides:
      - Architecture: architecture.md
      - Grasp mechanics: grasp.md
      - Scenarios: scenario.md
      - The world: world.md
      - Objects: objects.md
      - Grasp planning: planning.md
      - Recording: recording.md
      - Hardware: hardware.md
      - Rendering: rendering.md
      - The web viewer: viewer.md
      - In-hand rotation: rotation.md
      - The glove: glove.md
      - Pose retargeting: retargeting.md
      - Skills: skills.md
      - Skill transfer: transfer.md
      - The assistant: assistant.md
      - Experiments: experiments.md
      - Sweeps: sweeps.md
      - Benchmarks: benchmarks.md
      - Fuzzing: fuzzing.md
      - Regression: regression.md
  - Reference:
      - dexskill.core: reference/core.md
      - dexskill.grasp: reference/grasp.md
      - dexskill.hands: reference/hands.md
      - dexskill.devices: reference/devices.md
      - dexskill.sim: reference/sim.md
      - dexskill.control: reference/control.md
      - dexskill.planning: reference/planning.md
      - dexskill.experiments: reference/experiments.md
      - dexskill.skills: reference/skills.md
      - dexskill.viewer: reference/viewer.md
      - dexskill.cli: reference/cli.md
