site_name: visuomotor
site_description: Vision-guided robot manipulation with machine learning for battery-pack disassembly
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
nav:
  - Home: index.md
  - User guide:
      - Visual servoing (ch. 2): servo.md
      - LoLiMoT (§2.3.3): lolimot.md
      - Perception and calibration: calibration.md
      - AORLD (ch. 3): rl.md
      - AORLD beyond the experts: aorld.md
      - Contact-rich path following (ch. 4): contact.md
      - Disassembly cell (ch. 5): disassembly.md
      - Planning and teleoperation fallback: planning.md
      - Teleoperation and console: teleop.md
      - Perception of pack parts: perception.md
      - Reliability under faults: reliability.md
  - Results:
      - Overview: results/index.md
      - Visual servoing: results/servo.md
      - Cell skills: results/cell.md
      - Planning and execution: results/disassembly.md
      - Teleoperation: results/teleop.md
      - Tracking: results/track.md
      - Servoing on a tracked module: results/tracked_servo.md
  - Reference:
      - Command line: cli.md
      - Library tour: library.md
      - Conventions: conventions.md
      - Deviations from the thesis: deviations.md
      - Known limits: limits.md
      - Status: status.md
  - API:
      - spatial: api/spatial.md
      - camera: api/camera.md
      - features: api/features.md
      - servo: api/servo.md
      - kinematics: api/kinematics.md
      - robots: api/robots.md
      - sim: api/sim.md
      - vision: api/vision.md
      - learn: api/learn.md
      - envs: api/envs.md
      - rl: api/rl.md
      - contact: api/contact.md
      - disassembly: api/disassembly.md
      - planning: api/planning.md
      - teleop: api/teleop.md
      - console: api/console.md
      - perception: api/perception.md
      - bench: api/bench.md
