"""What ``make reproduce`` computes before anything is rendered: the paper's scenario runs
(``paper_scenarios``), the robust-design, envelope, memory, work-precision and MPC studies,
the shipped sweeps, and ``compute`` (``STUDIES``: section key -> compute step; ``compute_all``)."""
