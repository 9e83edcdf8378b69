"""The base of every layer: the exceptions (``errors``), the order of states, inputs, signals
and parameters (``vectors``), atomic files (``files``), the paper's printed numbers
(``paper``) and the one check of numbers, arrays, counts and memory (``validation``)."""
