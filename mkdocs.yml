site_name: quantgraph
site_description: Receding-horizon Grover adaptive search for trajectory optimisation (QuantGraph, arXiv 2512.15476), JAX-vectorized.
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  gen_reference.py
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
plugins:
  - search
  - mkdocs-jupyter:
      execute: false
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: false
            separate_signature: true
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Tutorials:
      - Table I, the static graph: tutorials/01_static_graph.ipynb
      - The double integrator (Fig. 3): tutorials/02_double_integrator.ipynb
      - The cart-pole swing-up (Fig. 4): tutorials/03_cart_pole.ipynb
      - Precision against bits: tutorials/04_precision_vs_bits.ipynb
      - Inverse optimal control: tutorials/05_inverse_optimal_control.ipynb
      - System identification: tutorials/06_system_identification.ipynb
      - Your own system: tutorials/07_your_own_system.ipynb
      - About the notebooks: notebooks.md
  - How-to guides:
      - Solve your own system: howto/own-system.md
      - QUBOs from LP files and qiskit: howto/qubo-files.md
      - Shortest paths on graphs: howto/graphs.md
      - Gradients and learning: howto/gradients.md
      - Large windows, batches, budgets: howto/large-windows.md
      - Gate level and noise: howto/circuits-noise.md
      - Sweeps, studies, clusters: howto/cluster-sweeps.md
      - Classical searches and feedback: howto/classical-and-feedback.md
  - Explanation:
      - The algorithm: algorithm.md
      - Why the simulation is cheap: simulation.md
      - The paper and its readings: paper.md
      - What is verified: verification.md
      - Architecture: architecture.md
  - Reference:
      - quantgraph: reference/index.md
      - model: reference/model.md
      - window: reference/window.md
      - search: reference/search.md
      - solver: reference/solver.md
      - graphs: reference/graphs.md
      - references: reference/references.md
      - circuits: reference/circuits.md
      - studies: reference/studies.md
      - interop: reference/interop.md
      - cli: reference/cli.md
      - cache: reference/cache.md
  - Results:
      - Benchmarks: benchmarks.md
      - Fidelity: results/fidelity.md
      - Precision: results/precision.md
      - Precision, cart pole: results/precision-cart-pole.md
      - Queries: results/queries.md
      - Warm start: results/warm-start.md
      - Noise: results/noise.md
      - Resources: results/resources.md
      - Learning: results/learning.md
      - Graphs: results/graphs.md
      - Hardware: results/hardware.md
      - Against classical solvers: results/classical.md
      - Feedback under imperfection: results/feedback.md
