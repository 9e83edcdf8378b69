"""What one ``hssv`` command does, as one library call: run (runtime/, studies/), render
(report/, plots), write the files each artifact's owner writes, and return a result object
that the command line only prints (docs/architecture.md, "Layers").

This layer sits above ``report/`` and below ``cli/``: a job may combine a computation with its
rendering, which neither studies (they do not draw) nor reports (they run nothing) may do.
"""
